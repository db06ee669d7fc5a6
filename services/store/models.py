"""SQLAlchemy 2 tables of the study database (architecture document, "Database").

Contract:
- Alembic owns the schema (``migrations/``); these models and the migrations
  must agree (checked by ``tests/store/test_migrations.py`` on SQLite and
  PostgreSQL). Add a column here, then a migration.
- Every cost term of Eq. 17 is its own float column on ``trials`` and
  ``controller_evaluations``, named exactly as ``hushtune.names.TERM_NAMES``
  (the columns are generated from that tuple). The columns hold the WEIGHTED
  contribution; unweighted values live in the JSON ``raw_terms``.
- A trial is identified by ``(study_id, number)``; a finished trial
  (``complete`` or ``failed``) is final and is never overwritten.
- Timestamps are stored as UTC and read back as timezone-aware UTC.
- Float columns never hold NaN or infinity (costs are finite by contract).
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    Double,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from hushtune.names import (
    FINAL_STUDY_STATUSES,
    FINAL_TRIAL_STATUSES,
    METRIC_NAMES,
    RUNNABLE_STUDY_STATUSES,
    TERM_NAMES,
    EvaluationStatus,
    StudyStatus,
    TrialStatus,
)

__all__ = ["FINAL_STUDY_STATUSES", "FINAL_TRIAL_STATUSES", "METRIC_NAMES", "TERM_NAMES"]

STUDY_STATUSES: tuple[str, ...] = tuple(StudyStatus)
RUNNABLE_STATUSES = RUNNABLE_STUDY_STATUSES
TRIAL_STATUSES: tuple[str, ...] = tuple(TrialStatus)
TRIAL_SORT_COLUMNS: tuple[str, ...] = ("status", "cost", *TERM_NAMES, "elapsed_s", "abort_reason")
"""The trial columns a trial table sorts by besides ``number``, each with its own index."""
TRIAL_FILTER_COLUMNS: tuple[str, ...] = ("status", "abort_reason", "cost")
"""The trial columns a trial table filters on (``services.store.queries.TrialFilter``)."""

# Stable constraint names so Alembic (and SQLite batch mode) can refer to them.
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

# SQLite only auto-increments INTEGER PRIMARY KEY; PostgreSQL gets BIGINT.
BigId = BigInteger().with_variant(Integer, "sqlite")


class UTCDateTime(TypeDecorator[dt.datetime]):
    """A datetime stored as naive UTC and returned timezone-aware (SQLite keeps no zone)."""

    impl = DateTime
    cache_ok = True

    def process_bind_param(self, value: dt.datetime | None, dialect: Any) -> dt.datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("UTCDateTime: naive datetimes are ambiguous; pass an aware datetime")
        return value.astimezone(dt.UTC).replace(tzinfo=None)

    def process_result_value(self, value: dt.datetime | None, dialect: Any) -> dt.datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=dt.UTC) if value.tzinfo is None else value.astimezone(dt.UTC)


def utcnow() -> dt.datetime:
    """The current time, timezone-aware UTC."""
    return dt.datetime.now(dt.UTC)


class Base(DeclarativeBase):
    """Declarative base with the naming convention shared with the migrations."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)


class ApiKey(Base):
    """An API key. Only its SHA-256 hash is stored; ``prefix`` identifies it in listings."""

    __tablename__ = "api_keys"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100))
    prefix: Mapped[str] = mapped_column(String(16), index=True)
    key_hash: Mapped[str] = mapped_column(String(128), unique=True)
    scopes: Mapped[list[str]] = mapped_column(JSON, default=list)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utcnow)
    last_used_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    revoked_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)


class Mission(Base):
    """A named waypoint mission (the two paper missions are preloaded)."""

    __tablename__ = "missions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    description: Mapped[str] = mapped_column(Text, default="")
    waypoints: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    builtin: Mapped[bool] = mapped_column(Boolean, default=False)
    owner_key_id: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id", ondelete="SET NULL"))
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utcnow)


class Campaign(Base):
    """A set of studies submitted and scheduled together (e.g. paper test cases x algorithms)."""

    __tablename__ = "campaigns"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    description: Mapped[str] = mapped_column(Text, default="")
    spec: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    owner_key_id: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id", ondelete="SET NULL"))
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utcnow)


class Study(Base):
    """One optimization study: spec, status, budget used, lease, optimizer state, best trial.

    ``lease_owner``/``lease_expires_at`` implement the scheduler lease: a
    scheduler drives a study only while it holds an unexpired lease, and every
    write of the scheduler is fenced on ``lease_owner`` (services.studies.scheduler).
    """

    __tablename__ = "studies"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    algorithm: Mapped[str] = mapped_column(String(32))
    spec: Mapped[dict[str, Any]] = mapped_column(JSON)
    scenario: Mapped[dict[str, Any]] = mapped_column(JSON)
    scenario_key: Mapped[str] = mapped_column(String(64))
    seed: Mapped[int] = mapped_column(BigInteger)
    batch_size: Mapped[int] = mapped_column(Integer)
    status: Mapped[str] = mapped_column(String(16), default=StudyStatus.QUEUED.value)
    stop_reason: Mapped[str | None] = mapped_column(String(64))
    error: Mapped[str | None] = mapped_column(Text)
    owner_key_id: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id", ondelete="SET NULL"))
    campaign_id: Mapped[int | None] = mapped_column(ForeignKey("campaigns.id", ondelete="SET NULL"))
    # Budget (limits) and usage.
    max_evaluations: Mapped[int | None] = mapped_column(Integer)
    max_active_seconds: Mapped[float | None] = mapped_column(Double)
    target_cost: Mapped[float | None] = mapped_column(Double)
    n_complete: Mapped[int] = mapped_column(Integer, default=0)
    n_failed: Mapped[int] = mapped_column(Integer, default=0)
    # Finished trials that took their result from the evaluation cache (services.studies.cache):
    # charged to the budget like any evaluation, but not simulated.
    n_cached: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    next_number: Mapped[int] = mapped_column(Integer, default=0)
    generation: Mapped[int] = mapped_column(Integer, default=0)
    # Generations whose results have been told to the optimizer; trials of later
    # generations are the outstanding batch (asked, committed, not yet told).
    told_generation: Mapped[int] = mapped_column(Integer, default=0)
    active_seconds: Mapped[float] = mapped_column(Double, default=0.0)
    sim_seconds: Mapped[float] = mapped_column(Double, default=0.0)
    # Optimizer state after the last committed ask or tell (JSON, see services.optimizers).
    optimizer_state: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    # Scheduler lease.
    lease_owner: Mapped[str | None] = mapped_column(String(128))
    lease_expires_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    heartbeat_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    # Best so far (denormalized so study pages never scan trials).
    best_trial_id: Mapped[int | None] = mapped_column(BigId)
    best_cost: Mapped[float | None] = mapped_column(Double)
    best_controller_id: Mapped[int | None] = mapped_column(Integer)
    warm_start_gains: Mapped[list[float] | None] = mapped_column(JSON)
    # A multi-objective study's front: trial numbers, reference point, hypervolume history
    # (services.studies.pareto); NULL for single-objective studies.
    pareto: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    # The baseline: {"source", "gains", "seed", "evaluation"}, written once by the scheduler when the
    # study first runs (migration 0002 says what each key holds); never changed afterwards.
    baseline: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    # The owner's free-text note (migration 0004): what the study was for, what was learnt.
    note: Mapped[str] = mapped_column(Text, default="", server_default="")
    # A scenario-set study (migration 0009): {"train": ScenarioSet.to_dict(), "heldout": ... | None},
    # resolved once at creation (services.studies.scenario_sets); NULL for a one-scenario study.
    scenario_set: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    # The held-out report, written once when the study ends: the best gains flown over the held-out
    # set ({"trial_id", "trial_number", "gains", "summary", "evaluation"}; or "error").
    heldout: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utcnow)
    started_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    updated_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime, default=utcnow, onupdate=utcnow)
    finished_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)

    __table_args__ = (
        Index("ix_studies_status", "status"),
        Index("ix_studies_campaign_id", "campaign_id"),
        Index("ix_studies_owner_key_id", "owner_key_id"),
        Index("ix_studies_created_at", "created_at"),
    )

    @property
    def n_done(self) -> int:
        """Trials finished (complete + failed): the evaluations charged to the budget."""
        return self.n_complete + self.n_failed

    @property
    def n_simulated(self) -> int:
        """Finished trials that were actually simulated (the evaluations minus the cache hits)."""
        return self.n_done - self.n_cached


class _EvaluationColumns:
    """Columns shared by trials and controller evaluations: cost, every term, metrics."""

    cost: Mapped[float | None] = mapped_column(Double)
    mission_time: Mapped[float | None] = mapped_column(Double)
    final_distance: Mapped[float | None] = mapped_column(Double)
    attitude_oscillation: Mapped[float | None] = mapped_column(Double)
    thrust_oscillation: Mapped[float | None] = mapped_column(Double)
    completion: Mapped[float | None] = mapped_column(Double)
    overshoot: Mapped[float | None] = mapped_column(Double)
    power: Mapped[float | None] = mapped_column(Double)
    noise: Mapped[float | None] = mapped_column(Double)
    no_movement: Mapped[float | None] = mapped_column(Double)
    raw_terms: Mapped[dict[str, float] | None] = mapped_column(JSON)
    mission_time_s: Mapped[float | None] = mapped_column(Double)
    waypoints_reached: Mapped[int | None] = mapped_column(Integer)
    n_waypoints: Mapped[int | None] = mapped_column(Integer)
    final_distance_m: Mapped[float | None] = mapped_column(Double)
    mean_power_w: Mapped[float | None] = mapped_column(Double)
    peak_power_w: Mapped[float | None] = mapped_column(Double)
    mean_swl_db: Mapped[float | None] = mapped_column(Double)
    peak_swl_db: Mapped[float | None] = mapped_column(Double)
    vinf_clamped_steps: Mapped[int | None] = mapped_column(Integer)
    abort_reason: Mapped[str | None] = mapped_column(String(64))
    eval_wall_time_s: Mapped[float | None] = mapped_column(Double)


class Trial(_EvaluationColumns, Base):
    """One candidate gain vector of a study and its outcome.

    Status goes ``pending`` (written with the optimizer state that asked it)
    -> ``running`` (dispatched; ``attempts`` counts dispatches, ``failures``
    those that raised or missed ``deadline_at``) -> ``complete`` or ``failed`` (final, with ``error``).
    A re-dispatched trial keeps its ``number`` and ``seed``.
    """

    __tablename__ = "trials"

    id: Mapped[int] = mapped_column(BigId, primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"))
    number: Mapped[int] = mapped_column(Integer)
    generation: Mapped[int] = mapped_column(Integer)
    gains: Mapped[list[float]] = mapped_column(JSON)
    seed: Mapped[int] = mapped_column(BigInteger)
    status: Mapped[str] = mapped_column(String(16), default=TrialStatus.PENDING.value)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    # Dispatches that ended in an error or a missed deadline; at max_attempts the trial fails.
    failures: Mapped[int] = mapped_column(Integer, default=0)
    error: Mapped[str | None] = mapped_column(Text)
    worker: Mapped[str | None] = mapped_column(String(200))
    scheduler: Mapped[str | None] = mapped_column(String(128))
    task_id: Mapped[str | None] = mapped_column(String(64))
    # A cache hit: the trial (same study) whose simulation this one copied; NULL when simulated.
    # No foreign key (migration 0004 says why).
    cached_from: Mapped[int | None] = mapped_column(BigId)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utcnow)
    dispatched_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    deadline_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    completed_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    # Active study seconds (summed across restarts) when the trial finished: convergence vs wall time.
    elapsed_s: Mapped[float | None] = mapped_column(Double)
    # A scenario-set study's per-scenario decomposition (migration 0009): [{"entry", "seed", "cost",
    # "terms", "abort_reason", "weight"}] in the set's order; NULL otherwise. Deferred: the trial
    # table never loads it.
    scenario_results: Mapped[list[dict[str, Any]] | None] = mapped_column(JSON, deferred=True)
    # The objective vector of a multi-objective study (spec order, natural units); NULL when the
    # study has none, the trial failed or its flight was infeasible (services.studies.objectives).
    objectives: Mapped[list[float] | None] = mapped_column(JSON)
    # Asynchronous studies (migration 0007): 1-based position in the optimizer's tell sequence, and
    # the number of results told when the trial was asked. NULL in generational studies.
    told_seq: Mapped[int | None] = mapped_column(Integer)
    asked_after: Mapped[int | None] = mapped_column(Integer)

    __table_args__ = (
        UniqueConstraint("study_id", "number", name="uq_trials_study_id_number"),
        # The scheduler's "asked but not told" query: the current generation only.
        Index("ix_trials_study_id_generation", "study_id", "generation"),
        # One index per sortable column of the trial table, ending in the number (the tie-break):
        # a sorted page is an index range scan however deep it is; on PostgreSQL each also carries
        # the filtered columns, so a filtered page or count never visits the table (migration 0004).
        *(
            Index(
                f"ix_trials_study_id_{c}",
                "study_id",
                c,
                "number",
                postgresql_include=[f for f in TRIAL_FILTER_COLUMNS if f != c],
            )
            for c in TRIAL_SORT_COLUMNS
        ),
    )


class Controller(Base):
    """A named gain set: manual baseline, automated Ziegler-Nichols, best of a study, or a user's."""

    __tablename__ = "controllers"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    description: Mapped[str] = mapped_column(Text, default="")
    source: Mapped[str] = mapped_column(String(32))  # manual | ziegler-nichols | study | user
    gains: Mapped[list[float]] = mapped_column(JSON)
    study_id: Mapped[int | None] = mapped_column(ForeignKey("studies.id", ondelete="SET NULL"))
    trial_id: Mapped[int | None] = mapped_column(BigId)
    cost: Mapped[float | None] = mapped_column(Double)
    owner_key_id: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id", ondelete="SET NULL"))
    # The owner's free-text note (migration 0004), beside the description given at creation.
    note: Mapped[str] = mapped_column(Text, default="", server_default="")
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utcnow)

    __table_args__ = (Index("ix_controllers_study_id", "study_id"),)


class ControllerEvaluation(_EvaluationColumns, Base):
    """A controller flown on a scenario over one or more seeds (paper Tables 6-7).

    The flights (table ``flights``, one per seed) are the work items the scheduler runs; the
    evaluation goes ``queued`` -> ``running`` (a flight was dispatched) -> ``complete`` (the
    shared columns hold the mean over seeds, ``mean_spl_receivers_db`` the first seed's noise
    map) or ``failed`` (``error`` says which seed and why). Finished is final.
    """

    __tablename__ = "controller_evaluations"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    controller_id: Mapped[int] = mapped_column(ForeignKey("controllers.id", ondelete="CASCADE"))
    scenario: Mapped[dict[str, Any]] = mapped_column(JSON)
    scenario_key: Mapped[str] = mapped_column(String(64))
    seed: Mapped[int] = mapped_column(BigInteger, default=0)
    """The first seed (the one whose noise map gives ``mean_spl_receivers_db``)."""
    seeds: Mapped[list[int]] = mapped_column(JSON)
    """Every seed flown, in request order (``flights.number`` indexes it)."""
    mission: Mapped[str] = mapped_column(String(100))
    """The mission's name as requested, or ``custom`` for waypoints given inline."""
    turbulence: Mapped[bool] = mapped_column(Boolean, default=False)
    status: Mapped[str] = mapped_column(String(16), default=EvaluationStatus.QUEUED)
    mean_spl_receivers_db: Mapped[float | None] = mapped_column(Double)
    mean_waypoints_reached: Mapped[float | None] = mapped_column(Double)
    """Mean over seeds, unrounded (``waypoints_reached`` holds it rounded, as for trials)."""
    error: Mapped[str | None] = mapped_column(Text)
    owner_key_id: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id", ondelete="SET NULL"))
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utcnow)
    completed_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)

    __table_args__ = (
        Index("ix_controller_evaluations_controller_id", "controller_id"),
        Index("ix_controller_evaluations_status", "status"),
    )


class Flight(Base):
    """One seed of a controller evaluation: a work item of the scheduler (``services.jobs``).

    Status goes ``queued`` -> ``running`` (claimed by the scheduler ``claimed_by`` with a
    compare-and-set, sent as task ``task_id``; ``attempts`` counts dispatches; the claimant
    renews ``heartbeat_at`` while it waits) -> ``complete`` (the worker's result stored) or
    ``failed`` (``error``). A dispatch past ``deadline_at``, or whose claimant stopped
    beating, goes back to ``queued`` until ``attempts`` reaches the bound. Finished is final.

    The result is stored as the worker sent it: ``evaluation`` (``Evaluation.to_dict()``),
    ``trace`` and ``noise_map`` with every array already zlib-compressed and base64-encoded
    (``{"dtype", "shape", "b64", "zlib": true}``). The arrays are nearly all of the bytes,
    so a second compression of the whole would only win back base64's third, at the price of
    recompressing on the scheduler's thread and decompressing on every read; and kept apart,
    the noise map is read without loading the trace. ``cost`` and ``abort_reason`` repeat
    the evaluation's, so that listing per-seed results never loads a payload.
    """

    __tablename__ = "flights"

    id: Mapped[int] = mapped_column(BigId, primary_key=True)
    evaluation_id: Mapped[int] = mapped_column(ForeignKey("controller_evaluations.id", ondelete="CASCADE"))
    number: Mapped[int] = mapped_column(Integer)
    seed: Mapped[int] = mapped_column(BigInteger)
    status: Mapped[str] = mapped_column(String(16), default=EvaluationStatus.QUEUED)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    task_id: Mapped[str | None] = mapped_column(String(64))
    claimed_by: Mapped[str | None] = mapped_column(String(128))
    dispatched_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    deadline_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    heartbeat_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)
    error: Mapped[str | None] = mapped_column(Text)
    worker: Mapped[str | None] = mapped_column(String(200))
    cost: Mapped[float | None] = mapped_column(Double)
    abort_reason: Mapped[str | None] = mapped_column(String(64))
    evaluation: Mapped[dict[str, Any] | None] = mapped_column(JSON, deferred=True)
    trace: Mapped[dict[str, Any] | None] = mapped_column(JSON, deferred=True)
    noise_map: Mapped[dict[str, Any] | None] = mapped_column(JSON, deferred=True)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utcnow)
    completed_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime)

    __table_args__ = (
        UniqueConstraint("evaluation_id", "seed", name="uq_flights_evaluation_id_seed"),
        # The dispatcher's claim (queued, oldest first) and its sweep of running flights.
        Index("ix_flights_status_id", "status", "id"),
    )


ALL_TABLES: tuple[str, ...] = tuple(Base.metadata.tables)
