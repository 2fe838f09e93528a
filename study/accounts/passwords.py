"""Passwords, hashed with argon2id through pwdlib; never stored, logged or compared as text.

The parameters are argon2-cffi's defaults (pwdlib's): 64 MiB of memory, 3 passes,
4 lanes, RFC 9106's second recommended choice. A hash or a check took 0.5 s (median
of 5) on the 2-core development machine under a load average of 9: the cost that makes
guessing a stolen hash slow, paid once per login.
"""

from __future__ import annotations

from functools import cache

from pwdlib import PasswordHash
from pwdlib.hashers.argon2 import Argon2Hasher

from study.accounts.errors import AccountError

MIN_PASSWORD_LENGTH = 12
"""The shortest password taken [characters]. NIST SP 800-63B asks at least 8 of any
password a person chooses; 12 because an account here can read a study's data."""
MAX_PASSWORD_LENGTH = 1024
"""The longest [characters]: enough for any pass phrase or manager, short enough that
hashing one is no way to tie up the server."""

_hasher = PasswordHash((Argon2Hasher(),))


def check_password(password: str) -> None:
    """Refuse a password that is too short or too long, saying what is valid."""
    if len(password) < MIN_PASSWORD_LENGTH:
        has = f"{len(password)} character" + ("" if len(password) == 1 else "s")
        raise AccountError(f"the password has {has}; valid: at least {MIN_PASSWORD_LENGTH} characters")
    if len(password) > MAX_PASSWORD_LENGTH:
        raise AccountError(f"the password is longer than the {MAX_PASSWORD_LENGTH} characters taken")


def hash_password(password: str) -> str:
    """The argon2id hash of ``password`` (PHC string: parameters and salt included)."""
    check_password(password)
    return _hasher.hash(password)


def verify_password(password: str, password_hash: str) -> bool:
    """Whether ``password`` is the one ``password_hash`` was made from (argon2's own
    constant-time comparison)."""
    if len(password) > MAX_PASSWORD_LENGTH:
        return False
    return _hasher.verify(password, password_hash)


@cache
def dummy_hash() -> str:
    """A hash of no one's password, with the real parameters: verified against when the
    account does not exist, so that the answer takes as long as for a real one."""
    return _hasher.hash("no account has this password: it only costs the time of a real check")
