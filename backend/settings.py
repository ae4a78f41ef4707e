"""Service settings (pydantic-settings): environment variables ``PARKOUR_*`` or a ``.env`` file.

FastAPI reads them through the overridable :func:`get_settings` dependency; tests build a
``Settings(...)`` directly and hand it to ``create_app``.
"""

from __future__ import annotations

import ipaddress
import re
from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from backend.recording.retention import RetentionPolicy

REPO_ROOT = Path(__file__).resolve().parents[1]
#: The host names served by default: loopback only.
LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "::1")
TOKEN_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,32}$")


class Settings(BaseSettings):
    """Everything the service needs to start; units in the field names ([s], [px], [B])."""

    model_config = SettingsConfigDict(env_prefix="PARKOUR_", env_file=".env", extra="ignore")

    data_dir: Path = Path("data")
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    token: SecretStr | None = None
    rig: str = Field(default="sim", description='"sim" or the path of a rig config file')
    pipeline: str = Field(
        default="backend.loop.pipeline:build_pipeline",
        description="module:callable that builds the FramePipeline from a PipelineContext",
    )
    params_file: Path | None = Field(
        default=None,
        description="a parameter file ([params], parkour tune's best.toml): the loop's starting "
        "α, γ, global planner, navigator settings and veto (backend/param_file.py)",
    )
    sim_seed: int = 0
    sim_scene: Literal["dense", "moving-target", "phantom", "channel"] = "dense"
    sim_perturb: str = Field(
        default="",
        description="the sim camera's perturbations, as parkour sim --perturb: "
        '"defocus=2,latency=1" (hardware/sim/perturb.py)',
    )
    sim_camera_mode: Literal["paced", "free"] = Field(
        default="paced",
        description='"paced" = 25 fps wall clock; "free" = as fast as the loop runs',
    )
    frontend_dir: Path = REPO_ROOT / "frontend"

    jpeg_quality: int = Field(default=80, ge=10, le=100)
    stream_max_width: int = Field(default=1024, ge=64, le=8192)
    ws_send_timeout_s: float = Field(default=5.0, gt=0)
    ws_max_message_bytes: int = Field(default=4096, ge=256)
    max_request_bytes: int = Field(default=65536, ge=1024)
    cors_origins: list[str] = Field(default_factory=list)
    allowed_hosts: list[str] = Field(
        default_factory=lambda: list(LOOPBACK_HOSTS),
        description='Host names the service answers (DNS-rebinding guard); "*" = any',
    )
    tokens: SecretStr | None = Field(
        default=None, description="named operator tokens: name=token pairs, comma-separated"
    )
    ws_max_clients: int = Field(default=64, ge=1, le=10_000)
    ws_messages_per_s: float = Field(default=5.0, gt=0, description="per /ws client [Hz]")
    ws_message_burst: int = Field(default=20, ge=1, description="messages [n]")
    lease_ttl_s: float = Field(
        default=10.0, gt=0, le=3600, description="a silent holder loses the lease; run pauses"
    )
    auth_failures_per_min: float = Field(default=10.0, gt=0, description="per client address")

    lost_robot_frames: int = Field(default=25, ge=1, le=10000)
    camera_timeout_s: float = Field(default=1.0, gt=0, le=60)
    stale_frame_s: float = Field(
        default=0.25, gt=0, le=10, description="older frames never drive coils"
    )
    telemetry_batch_rows: int = Field(default=50, ge=1, le=10000)
    telemetry_flush_s: float = Field(default=1.0, gt=0)

    record_video: bool = True
    video_fps: float = Field(default=25.0, gt=0)
    video_segment_frames: int = Field(default=1500, ge=1)
    video_codec: Literal["h264", "mp4v", "vp80"] = Field(
        default="h264",
        description='"h264" (MP4, through PyAV) plays in browsers and keeps up with 25 fps; "mp4v"'
        ' does not play in browsers; "vp80" (WebM) plays but is too slow for 25 fps at 1024 px',
    )

    recording_min_free_gb: float = Field(
        default=1.0,
        ge=0,
        description="free-space floor of the data disk [GB]: below it no run starts, and a "
        "running run stops being recorded (0 = no floor)",
    )
    retention: str = Field(
        default="",
        description="bounds on the recordings, e.g. max_gb=200,max_age_days=30,keep_pinned=true "
        "(empty = keep everything); the oldest unpinned runs go first",
    )
    record_frames: bool = Field(
        default=True, description="keep each run's stream JPEGs for browser replay"
    )
    frame_archive_queue: int = Field(default=64, ge=1, le=10_000, description="frames [n]")
    frame_archive_max_fps: float = Field(
        default=0.0, ge=0, description="keep at most this rate for replay [Hz] (0 = every frame)"
    )
    frame_archive_fsync_s: float = Field(
        default=2.0,
        ge=0,
        description="fsync period [s] (0 = never; a killed process loses "
        "only queued frames either way)",
    )

    def frames_dir(self, run_id: int) -> Path:
        """A run's frame archive (:mod:`backend.recording.frame_archive`)."""
        return self.data_dir / "frames" / f"run_{run_id:06d}"

    @property
    def db_path(self) -> Path:
        return self.data_dir / "parkour.sqlite3"

    @property
    def operator_state_path(self) -> Path:
        """The operator's state across restarts (:mod:`backend.service.operator_state`)."""
        return self.data_dir / "operator_state.json"

    @property
    def video_dir(self) -> Path:
        return self.data_dir / "video"

    @property
    def clips_dir(self) -> Path:
        """Clips of the stream recorded on demand (:mod:`backend.service.media`)."""
        return self.data_dir / "clips"

    @property
    def snapshots_dir(self) -> Path:
        """Snapshots on demand (:mod:`backend.service.media`)."""
        return self.data_dir / "snapshots"

    @property
    def token_value(self) -> str | None:
        return self.token.get_secret_value() if self.token else None

    @property
    def named_tokens(self) -> dict[str, str]:
        """``PARKOUR_TOKENS`` as {token: name}: the name is the holder's identity."""
        return _parse_tokens(self.tokens.get_secret_value()) if self.tokens else {}

    @property
    def auth_required(self) -> bool:
        return self.token_value is not None or bool(self.named_tokens)

    @field_validator("retention")
    @classmethod
    def _retention_parses(cls, retention: str) -> str:
        RetentionPolicy.parse(retention)  # a ValueError names the keys it takes
        return retention

    @field_validator("token")
    @classmethod
    def _token_not_blank(cls, token: SecretStr | None) -> SecretStr | None:
        if token is not None and _blank(token.get_secret_value()):
            raise ValueError(TOKEN_BLANK.format("PARKOUR_TOKEN"))
        return token

    @field_validator("tokens")
    @classmethod
    def _tokens_parse(cls, tokens: SecretStr | None) -> SecretStr | None:
        if tokens is not None:
            _parse_tokens(tokens.get_secret_value())
        return tokens


TOKEN_BLANK = "{} is blank or has surrounding whitespace: nobody could send it"


def _blank(token: str) -> bool:
    return not token.strip() or token != token.strip()


def _parse_tokens(text: str) -> dict[str, str]:
    """``alice=tok1,bob=tok2`` → {token: name}; names are 1-32 of [A-Za-z0-9_.-], unique."""
    by_token: dict[str, str] = {}
    for pair in filter(None, (p.strip() for p in text.split(","))):
        name, sep, token = pair.partition("=")
        if not sep or not TOKEN_NAME.match(name):
            raise ValueError("PARKOUR_TOKENS must be name=token pairs (names: [A-Za-z0-9_.-])")
        if _blank(token):
            raise ValueError(TOKEN_BLANK.format(f"PARKOUR_TOKENS entry {name!r}"))
        if token in by_token or name in by_token.values():
            raise ValueError(f"PARKOUR_TOKENS repeats a name or a token ({name!r})")
        by_token[token] = name
    if not by_token:
        raise ValueError("PARKOUR_TOKENS is set but names no token")
    return by_token


class BindRefused(ValueError):
    """Binding a non-loopback interface without a configured token."""


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback IP literals (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(settings: Settings) -> None:
    """Refuse to listen beyond loopback unless a bearer token protects the control endpoints."""
    if not is_loopback(settings.host) and not settings.auth_required:
        raise BindRefused(
            f"refusing to bind {settings.host}: set PARKOUR_TOKEN to serve other interfaces"
        )


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings; override with ``app.dependency_overrides[get_settings]``."""
    return Settings()
