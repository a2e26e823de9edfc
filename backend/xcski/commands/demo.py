"""`xcski demo [--reset]`: load the demo team, athletes, sessions and analyses."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from xcski.settings import Settings, load_settings

if TYPE_CHECKING:  # the demo builder loads the engines; the CLI imports it only when it runs
    from xcski.demo.build import DemoLogin


def print_login(login: DemoLogin) -> None:
    password = login.password or "(the password you set for this account)"
    print(
        f"demo: {login.athletes} athletes, {login.sessions} sessions, {login.jobs} analyses "
        f"in {login.seconds:.0f} s",
        flush=True,
    )
    print(f"demo login: {login.email} / {password}", flush=True)


def load_demo_if_empty(settings: Settings, email: str | None = None, password: str | None = None) -> None:
    from xcski.demo.build import load_demo_if_empty as load

    login = load(settings, email=email, password=password, say=lambda m: print(m, file=sys.stderr))
    if login is not None:
        print_login(login)


def cmd_demo(args: argparse.Namespace) -> int:
    from xcski.demo.build import build_demo
    from xcski.store.bootstrap import ensure_database

    settings = load_settings()
    ensure_database(settings)
    login = build_demo(settings, reset=args.reset, say=lambda m: print(m, file=sys.stderr))
    print_login(login)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="load the demo data (real public recordings + synthetic sessions)")
    p.add_argument("--reset", action="store_true", help="delete the demo team's data first and rebuild it")
    p.set_defaults(func=cmd_demo)
