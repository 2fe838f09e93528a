"""Passwords: argon2id hashes (PHC strings, salted), verified by argon2 itself; too
short or too long refused in words; the dummy hash costs what a real one does."""

import pytest

from study.accounts.errors import AccountError
from study.accounts.passwords import (
    MAX_PASSWORD_LENGTH,
    MIN_PASSWORD_LENGTH,
    dummy_hash,
    hash_password,
    verify_password,
)

PASSWORD = "correct horse battery staple"


def _parameters(phc: str) -> str:
    """'$argon2id$v=19$m=65536,t=3,p=4$salt$hash' -> 'argon2id$v=19$m=65536,t=3,p=4'."""
    return "$".join(phc.split("$")[1:4])


def test_a_hash_is_argon2id_with_a_salt_of_its_own_and_never_the_password():
    first, second = hash_password(PASSWORD), hash_password(PASSWORD)

    assert first.startswith("$argon2id$v=19$")
    assert PASSWORD not in first
    assert first != second  # each hash has its own random salt
    assert verify_password(PASSWORD, first)
    assert verify_password(PASSWORD, second)


def test_the_parameters_are_rfc_9106s_second_choice():
    """RFC 9106 section 4, the second recommended option: 64 MiB, 3 passes, 4 lanes."""
    assert _parameters(hash_password(PASSWORD)) == "argon2id$v=19$m=65536,t=3,p=4"


@pytest.mark.parametrize(
    "wrong", ["", "correct horse battery stapl", "Correct horse battery staple", PASSWORD + " "]
)
def test_a_wrong_password_does_not_verify(wrong):
    assert not verify_password(wrong, hash_password(PASSWORD))


def test_a_password_shorter_than_the_minimum_is_refused_saying_the_minimum():
    with pytest.raises(AccountError, match=f"at least {MIN_PASSWORD_LENGTH}"):
        hash_password("x" * (MIN_PASSWORD_LENGTH - 1))
    assert verify_password("x" * MIN_PASSWORD_LENGTH, hash_password("x" * MIN_PASSWORD_LENGTH))


def test_a_password_longer_than_the_maximum_is_refused_and_never_verifies():
    with pytest.raises(AccountError, match=str(MAX_PASSWORD_LENGTH)):
        hash_password("x" * (MAX_PASSWORD_LENGTH + 1))
    assert not verify_password("x" * (MAX_PASSWORD_LENGTH + 1), hash_password(PASSWORD))


def test_the_dummy_hash_has_the_real_parameters_and_matches_no_likely_password():
    assert _parameters(dummy_hash()) == _parameters(hash_password(PASSWORD))
    assert not verify_password(PASSWORD, dummy_hash())
