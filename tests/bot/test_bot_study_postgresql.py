"""A bot does a whole shortened study against a real serve on PostgreSQL, the bot killed
once and the server SIGKILLed mid-trial once, each started again (tests/bot/bot_study.py)."""

import pytest

from tests.bot.bot_study import check_a_whole_study, make_participant


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_a_bot_does_a_whole_study_and_the_database_holds_what_it_did(database_url, tmp_path):
    check_a_whole_study(make_participant(database_url, tmp_path), tmp_path)
