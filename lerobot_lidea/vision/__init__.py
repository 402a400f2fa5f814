"""Image encoders shared by distillation and the policy (one DINOv3 module below both)."""
