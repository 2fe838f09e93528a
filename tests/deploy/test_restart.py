"""The whole stack taken down (its volumes kept) and brought up again: what the study
stored is all there, and the participant's link still answers."""

from tests.deploy.conftest import Visit
from tests.deploy.stack import Stack

COUNTS = (
    "SELECT (SELECT count(*) FROM participant), (SELECT count(*) FROM trial),"
    " (SELECT count(*) FROM tick_batch), (SELECT sum(n_ticks) FROM tick_batch),"
    " (SELECT count(*) FROM response), (SELECT count(*) FROM audit_entry)"
)


def test_the_data_outlive_the_stack_taken_down_and_up(stack: Stack, visit: Visit):
    before = stack.psql(COUNTS)
    stack.down()
    assert stack.containers("db", stopped=True) == []
    stack.up()
    assert stack.psql(COUNTS) == before
    assert stack.request("GET", f"/api/p/{visit.token}").status == 200
