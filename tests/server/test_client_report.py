"""The page's reports over a trial: how long it sent input too slowly."""

import pytest

from server.live.client_report import MAX_REPORT_GAP_S, SLOW_SEND_HZ, ClientHealth, ClientReport

SLOW, WELL = ClientReport(send_hz=SLOW_SEND_HZ - 20, view_reduced=True), ClientReport(60.0, False)


def test_no_report_no_record():
    assert ClientHealth().as_record() is None


def test_slow_time_is_the_time_covered_by_slow_reports():
    health = ClientHealth()
    health.reset(10.0)
    health.report(WELL, 11.0)  # 10..11 s well
    health.report(SLOW, 12.0)  # 11..12 s slow
    health.report(SLOW, 13.0)  # 12..13 s slow
    health.report(WELL, 14.0)  # 13..14 s well
    assert health.as_record() == {
        "send_hz": 60.0,
        "view_reduced": False,
        "layout": None,
        "slow_s": pytest.approx(2.0),
    }


def test_a_gap_between_reports_counts_at_most_the_longest_gap():
    health = ClientHealth()
    health.reset(0.0)
    health.report(SLOW, 30.0)  # the page was away; it speaks for its last moments only
    assert health.slow_s == MAX_REPORT_GAP_S


def test_a_reset_starts_the_count_again_and_keeps_the_latest_report():
    health = ClientHealth()
    health.reset(0.0)
    health.report(SLOW, 1.0)
    health.reset(1.5)
    assert health.as_record() == {
        "send_hz": SLOW.send_hz,
        "view_reduced": True,
        "layout": None,
        "slow_s": 0.0,
    }
    health.report(SLOW, 2.0)
    assert health.slow_s == pytest.approx(0.5), "from the reset on"
