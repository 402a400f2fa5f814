"""``lidea-benchmark``: LIDEA's claims measured in the simulator, cell by cell (docs/benchmark.md)."""
