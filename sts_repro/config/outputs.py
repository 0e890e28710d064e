"""What a stage writes and where: the ``logging`` group (``conf/logging/default.yaml``,
rerun recordings and videos) and the ``paths`` group (``conf/paths/default.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class VideoConfig:
    enabled: bool
    fps: int
    width: int
    height: int
    camera: str
    shadows: bool
    multisamples: int
    crf: int
    preset: str


@dataclass
class LoggingConfig:
    enabled: bool
    application_id: str
    series_rate_hz: float | None  # null: every 1 kHz sample
    scene_rate_hz: float
    video: VideoConfig


@dataclass
class PathsConfig:
    artifacts_dir: str
    reference_dir: str
    training_dir: str
    evaluation_dir: str
    sweep_dir: str
    report_dir: str
    rerun_dir: str
    video_dir: str
    bench_dir: str
