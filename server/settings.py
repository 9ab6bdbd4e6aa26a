"""Service settings: every limit and path, read from SEDLAB_* environment variables."""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from sedlab.engine import REPO, SEDSIM


class LtiPlatform(BaseModel):
    """One LMS registered with the lab as an LTI 1.3 platform (from its developer key)."""

    issuer: str
    client_id: str
    auth_login_url: str
    auth_token_url: str
    jwks_url: str
    deployment_ids: list[str] = Field(min_length=1)


class Settings(BaseSettings):
    """Embedded defaults: SQLite store and run folders under ./var, local mpirun."""

    model_config = SettingsConfigDict(env_prefix="SEDLAB_")

    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=1, le=65535)
    var_dir: Path = Path("var")
    web_dir: Path = REPO / "web"
    sedsim: Path = SEDSIM
    mpirun: str = "mpirun"
    # Separate mpirun jobs would each bind rank 0 to core 0; the runner shares out cores itself.
    mpirun_args: list[str] = ["--bind-to", "none"]
    # the cores this process may use (a container's cpuset, not the host's count)
    cores: int = Field(default_factory=lambda: len(os.sched_getaffinity(0)), ge=1)

    max_ranks: int = Field(default=8, ge=1, le=1024)
    max_grains: int = Field(default=100_000, ge=1)
    max_steps: int = Field(default=100_000_000, ge=1)
    max_stored_values: int = Field(
        default=2_000_000, ge=1, description="frames x grains a run may store"
    )
    default_wall_seconds: float = Field(default=600, gt=0)
    max_wall_seconds: float = Field(default=3600, gt=0)
    per_student_cap: int = Field(default=4, ge=1, description="queued plus running runs")
    cancel_grace_seconds: float = Field(default=5, ge=0)
    max_body_bytes: int = Field(default=256 * 1024, ge=1024)
    max_report_bytes: int = Field(
        default=32 * 1024 * 1024,
        ge=1024,
        description="body of a report submission or export (POST /api/reports, "
        "/api/reports/bundle): a 20 MiB bundle as a zip, or its figures in base64 JSON",
    )
    progress_interval_seconds: float = Field(default=0.25, gt=0)
    comment_bank: Path = Field(
        default=REPO / "grading" / "comments.json",
        description="the feedback pages' comment bank (JSON per criterion and level, as "
        "grading/comments.json)",
    )
    min_free_bytes: int = Field(
        default=256 * 1024 * 1024,
        ge=0,
        description="free space the store and run folders must have for a new run (HTTP 507 "
        "below it) and for /health/ready",
    )

    # Where runs execute (server/backends.py): local mpirun, mpirun across a hostfile's hosts,
    # or batch jobs of a Slurm cluster.
    backend: Literal["local", "hostfile", "slurm"] = "local"
    shared_runs_dir: Path | None = Field(
        default=None,
        description="run folders on a file system every node sees at the same path (hostfile, "
        "slurm); var/runs if unset",
    )
    hostfile: Path | None = Field(
        default=None, description="Open MPI hostfile (`host slots=N` lines) for backend=hostfile"
    )
    slurm_partition: str | None = None
    slurm_account: str | None = None
    slurm_conf: Path | None = Field(default=None, description="SLURM_CONF for the Slurm commands")
    slurm_bin_dir: Path | None = Field(
        default=None, description="sbatch, squeue, ...; PATH if unset"
    )
    slurm_launcher: Literal["srun", "mpirun"] = "srun"
    slurm_srun_mpi: str = Field(default="pmix", description="srun --mpi= plugin Open MPI uses")
    slurm_srun_args: list[str] = []
    slurm_sbatch_args: list[str] = Field(default=[], description="more sbatch options, e.g. --qos")
    slurm_poll_seconds: float = Field(default=1.0, gt=0, description="between squeue calls")
    slurm_command_seconds: float = Field(default=30, gt=0, description="limit of one command")
    slurm_max_ranks: int = Field(
        default=4096, ge=1, description="ranks of the runs submitted to Slurm at once"
    )

    instructor_token: str | None = None

    # --- identity and isolation (SECURITY.md) ---
    trusted_header: str | None = Field(
        default=None,
        description="header a campus SSO proxy sets to the user's login; off if unset. The "
        "proxy must strip it (and trusted_course_header) from every client request",
    )
    trusted_course_header: str | None = Field(
        default=None, description="header the proxy sets to the course id; else default_course"
    )
    trusted_proxies: list[str] = Field(
        default=["127.0.0.1", "::1"],
        description="client addresses whose trusted_header is believed (the proxy's)",
    )
    default_course: str = Field(
        default="lab", pattern=r"^[a-z0-9][a-z0-9-]{0,39}$", description="course of proxy users"
    )
    session_idle_seconds: float = Field(default=2 * 3600, gt=0, le=30 * 86400)
    session_max_seconds: float = Field(default=12 * 3600, gt=0, le=90 * 86400)
    signin_code_seconds: float = Field(
        default=14 * 86400, gt=0, description="how long a roster sign-in code stays valid"
    )
    password_memory_kib: int = Field(
        default=65536, ge=19456, description="argon2id memory per hash (OWASP's floor: 19 MiB)"
    )
    password_time_cost: int = Field(default=3, ge=2, description="argon2id passes per hash")
    signin_failures: int = Field(
        default=5, ge=1, description="failed sign-ins per login in 15 minutes before a pause"
    )
    secure_cookies: Literal["auto", "always", "never"] = Field(
        default="auto", description="auto: Secure cookies when the request came over https"
    )
    frame_ancestors: str = Field(
        default="'none'", description="CSP frame-ancestors: who may frame the page"
    )
    public_url: str | None = Field(
        default=None, description="https://host the lab is reached at (LTI redirect_uri)"
    )
    lti_platforms: list[LtiPlatform] = Field(
        default=[], description="registered LTI 1.3 platforms (JSON list)"
    )
    max_upload_bytes: int = Field(default=256 * 1024, ge=1024, description="one profile table")
    max_uploads: int = Field(default=50, ge=1, description="files in one student's upload area")
    check_seconds: float = Field(default=10, gt=0, le=120, description="one sedsim --check")
    check_concurrency: int = Field(default=4, ge=1, description="checks at once, all students")
    check_cap_per_student: int = Field(default=2, ge=1, description="checks at once, one student")

    @property
    def db_path(self) -> Path:
        return self.var_dir / "sedlab.sqlite3"

    @property
    def runs_dir(self) -> Path:
        return self.shared_runs_dir or self.var_dir / "runs"

    def resolved_instructor_token(self) -> str:
        """The configured token, else one generated on first start and kept under var/."""
        if self.instructor_token:
            return self.instructor_token
        path = self.var_dir / "instructor_token"
        if path.exists():
            return path.read_text().strip()
        self.var_dir.mkdir(parents=True, exist_ok=True)
        token = secrets.token_urlsafe(24)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(token + "\n")
        return token
