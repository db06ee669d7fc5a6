"""Flights: every seed of a controller evaluation is a work item of the scheduler.

Adds the table ``flights`` (one row per evaluation and seed: status, attempts, claim, task,
deadline, heartbeat, and the worker's result: evaluation, trace and noise map) and gives
``controller_evaluations`` real columns for what its ``indicators`` JSON used to hold
(``seeds``, ``mission``, ``turbulence``, ``mean_spl_receivers_db``, ``mean_waypoints_reached``);
``indicators`` (which also carried the old runner's claim time and per-seed costs) is dropped.

Existing rows keep their results. Each evaluation gets one flight per seed: a complete
evaluation's flights are ``queued`` with their stored cost, so the scheduler computes the trace
and noise map once (the simulator is deterministic: the same flight that was scored) while the
evaluation itself stays complete; a failed evaluation's flights are failed with its error; a
queued or running one (the old runner's claim means nothing now) is queued again.

Revision ID: 0003_flights
Revises: 0002_study_baseline
Create Date: 2026-12-18
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op

revision: str = "0003_flights"
down_revision: str | None = "0002_study_baseline"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

BigId = sa.BigInteger().with_variant(sa.Integer(), "sqlite")

# Lightweight table handles for the data steps (the models may have moved on since).
_evaluations = sa.table(
    "controller_evaluations",
    sa.column("id", sa.Integer()),
    sa.column("seed", sa.BigInteger()),
    sa.column("status", sa.String()),
    sa.column("error", sa.Text()),
    sa.column("indicators", sa.JSON()),
    sa.column("seeds", sa.JSON()),
    sa.column("mission", sa.String()),
    sa.column("turbulence", sa.Boolean()),
    sa.column("mean_spl_receivers_db", sa.Double()),
    sa.column("mean_waypoints_reached", sa.Double()),
)
_flights = sa.table(
    "flights",
    sa.column("evaluation_id", sa.Integer()),
    sa.column("number", sa.Integer()),
    sa.column("seed", sa.BigInteger()),
    sa.column("status", sa.String()),
    sa.column("attempts", sa.Integer()),
    sa.column("error", sa.Text()),
    sa.column("cost", sa.Double()),
    sa.column("abort_reason", sa.String()),
    sa.column("created_at", sa.DateTime()),
)


def upgrade() -> None:
    with op.batch_alter_table("controller_evaluations", schema=None) as batch_op:
        batch_op.add_column(sa.Column("seeds", sa.JSON(), nullable=True))
        batch_op.add_column(sa.Column("mission", sa.String(length=100), nullable=True))
        batch_op.add_column(sa.Column("turbulence", sa.Boolean(), nullable=True))
        batch_op.add_column(sa.Column("mean_spl_receivers_db", sa.Double(), nullable=True))
        batch_op.add_column(sa.Column("mean_waypoints_reached", sa.Double(), nullable=True))

    flights = _move_indicators_out()

    with op.batch_alter_table("controller_evaluations", schema=None) as batch_op:
        batch_op.alter_column("seeds", existing_type=sa.JSON(), nullable=False)
        batch_op.alter_column("mission", existing_type=sa.String(length=100), nullable=False)
        batch_op.alter_column("turbulence", existing_type=sa.Boolean(), nullable=False)
        batch_op.drop_column("indicators")

    # Created after the table rebuild above: on SQLite, batch mode drops and recreates
    # controller_evaluations, which would cascade into the flights.
    op.create_table(
        "flights",
        sa.Column("id", BigId, nullable=False),
        sa.Column("evaluation_id", sa.Integer(), nullable=False),
        sa.Column("number", sa.Integer(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("task_id", sa.String(length=64), nullable=True),
        sa.Column("claimed_by", sa.String(length=128), nullable=True),
        sa.Column("dispatched_at", sa.DateTime(), nullable=True),
        sa.Column("deadline_at", sa.DateTime(), nullable=True),
        sa.Column("heartbeat_at", sa.DateTime(), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("worker", sa.String(length=200), nullable=True),
        sa.Column("cost", sa.Double(), nullable=True),
        sa.Column("abort_reason", sa.String(length=64), nullable=True),
        sa.Column("evaluation", sa.JSON(), nullable=True),
        sa.Column("trace", sa.JSON(), nullable=True),
        sa.Column("noise_map", sa.JSON(), nullable=True),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.Column("completed_at", sa.DateTime(), nullable=True),
        sa.ForeignKeyConstraint(
            ["evaluation_id"],
            ["controller_evaluations.id"],
            name=op.f("fk_flights_evaluation_id_controller_evaluations"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_flights")),
        sa.UniqueConstraint("evaluation_id", "seed", name="uq_flights_evaluation_id_seed"),
    )
    with op.batch_alter_table("flights", schema=None) as batch_op:
        batch_op.create_index("ix_flights_status_id", ["status", "id"], unique=False)
    if flights:
        op.get_bind().execute(sa.insert(_flights), flights)


def _move_indicators_out() -> list[dict[str, Any]]:
    """Fill the new columns from ``indicators``; return one flight per seed (module docstring)."""
    conn = op.get_bind()
    now = dt.datetime.now(dt.UTC).replace(tzinfo=None)  # UTCDateTime stores naive UTC
    rows = conn.execute(
        sa.select(_evaluations.c.id, _evaluations.c.seed, _evaluations.c.status, _evaluations.c.error,
                  _evaluations.c.indicators)
    ).all()  # fmt: skip
    flights: list[dict[str, Any]] = []
    for row in rows:
        ind: dict[str, Any] = dict(row.indicators or {})
        seeds = [int(s) for s in ind.get("seeds", [row.seed])]
        per_seed = {int(p["seed"]): p for p in ind.get("per_seed", [])}
        status = {"complete": "complete", "failed": "failed"}.get(row.status, "queued")
        conn.execute(
            sa.update(_evaluations)
            .where(_evaluations.c.id == row.id)
            .values(
                seeds=seeds,
                mission=str(ind.get("mission", "custom"))[:100],
                turbulence=bool(ind.get("turbulence", False)),
                mean_spl_receivers_db=ind.get("mean_spl_receivers_db"),
                mean_waypoints_reached=ind.get("mean_waypoints_reached"),
                status=status,
            )
        )
        flights += [
            {
                "evaluation_id": row.id,
                "number": k,
                "seed": seed,
                "status": "failed" if status == "failed" else "queued",
                "attempts": 0,
                "error": row.error if status == "failed" else None,
                "cost": per_seed.get(seed, {}).get("cost"),
                "abort_reason": per_seed.get(seed, {}).get("abort_reason"),
                "created_at": now,
            }
            for k, seed in enumerate(seeds)
        ]
    return flights


def downgrade() -> None:
    with op.batch_alter_table("controller_evaluations", schema=None) as batch_op:
        batch_op.add_column(sa.Column("indicators", sa.JSON(), nullable=True))
    conn = op.get_bind()
    rows = conn.execute(sa.select(_evaluations)).all()
    for row in rows:
        flights = conn.execute(
            sa.select(_flights.c.seed, _flights.c.cost, _flights.c.abort_reason)
            .where(_flights.c.evaluation_id == row.id)
            .order_by(_flights.c.number)
        ).all()
        ind: dict[str, Any] = {
            "seeds": list(row.seeds or [row.seed]),
            "mission": row.mission,
            "turbulence": bool(row.turbulence),
        }
        if row.status == "complete":
            ind["per_seed"] = [
                {"seed": int(f.seed), "cost": f.cost, "abort_reason": f.abort_reason} for f in flights
            ]
            ind["mean_spl_receivers_db"] = row.mean_spl_receivers_db
            ind["mean_waypoints_reached"] = row.mean_waypoints_reached
        conn.execute(sa.update(_evaluations).where(_evaluations.c.id == row.id).values(indicators=ind))

    with op.batch_alter_table("flights", schema=None) as batch_op:
        batch_op.drop_index("ix_flights_status_id")
    op.drop_table("flights")
    with op.batch_alter_table("controller_evaluations", schema=None) as batch_op:
        batch_op.drop_column("mean_waypoints_reached")
        batch_op.drop_column("mean_spl_receivers_db")
        batch_op.drop_column("turbulence")
        batch_op.drop_column("mission")
        batch_op.drop_column("seeds")
