"""The password rule, in one place for the API, the CLI and the first admin: at least MIN_LENGTH
characters and not one of the passwords people pick most often (common_passwords.txt, see its
SOURCE note), which are the first an attacker tries."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

MIN_LENGTH = 10
MAX_LENGTH = 1000  # argon2 hashes any length; this bounds the work one request can ask for
COMMON_PASSWORDS = Path(__file__).resolve().parent / "common_passwords.txt"


@lru_cache(maxsize=1)
def _common() -> frozenset[str]:
    return frozenset(line.strip() for line in COMMON_PASSWORDS.read_text(encoding="utf-8").splitlines())


def password_problem(password: str) -> str | None:
    """Why ``password`` may not be used, in a sentence for the person choosing it; None if it may."""
    if len(password) < MIN_LENGTH:
        return f"the password must have at least {MIN_LENGTH} characters"
    if len(password) > MAX_LENGTH:
        return f"the password must have at most {MAX_LENGTH} characters"
    if password.strip().lower() in _common():
        return "this password is one of the most common ones, which are tried first; choose another"
    return None


def check_password(password: str) -> str:
    """``password`` if it may be used, else ValueError with the reason (pydantic turns it into a 422)."""
    problem = password_problem(password)
    if problem is not None:
        raise ValueError(problem)
    return password
