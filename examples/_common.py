"""Shared argument handling of the examples: an output folder and a --quick switch for reduced budgets."""

from __future__ import annotations

import argparse
from pathlib import Path

#: budgets of --quick (used by the test that runs every example)
QUICK = dict(hover_pop_size=12, hover_generations=8, route_pop_size=10, route_iterations=10)


def parse_args(doc: str, default_out: str):
    p = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    p.add_argument("--out", default=default_out, help=f"folder for the pictures and plans (default {default_out})")
    p.add_argument("--quick", action="store_true", help="reduced budgets (seconds instead of the paper's)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return args, out


def budgets(quick: bool) -> dict:
    return dict(QUICK) if quick else {}
