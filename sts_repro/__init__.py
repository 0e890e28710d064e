"""sts_repro: a reproducible sit-to-stand exoskeleton control pipeline (MuJoCo, dm-control, TorchRL)."""
