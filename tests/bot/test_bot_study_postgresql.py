"""Bots do a whole shortened study against a real serve on PostgreSQL, one bot killed
once and the server SIGKILLed once during two bots' trials, each started again
(tests/bot/bot_study.py)."""

import pytest

from tests.bot.bot_study import check_a_whole_study

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_bots_do_a_whole_study_and_the_database_holds_what_they_did(database_url, tmp_path):
    check_a_whole_study(database_url, tmp_path)
