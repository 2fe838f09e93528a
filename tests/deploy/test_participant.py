"""A participant made with the CLI in the app's container does a trial through the proxy
(`pointandgo bot` on this machine, over HTTPS and secure websockets), and the database in
its container holds the trial and every one of its ticks."""

from tests.deploy.conftest import HELD_OPEN_S, Visit
from tests.deploy.stack import Stack


def test_the_bots_trial_through_the_proxy_is_stored_whole(stack: Stack, visit: Visit):
    trial = f"SELECT kind, outcome, ticks FROM trial WHERE id = {visit.first_trial}"
    ((kind, outcome, ticks),) = stack.psql(trial)
    assert (kind, visit.lines[-1]["step"]) == ("free", "b1-tutorial")
    assert outcome != "running"
    ((stored,),) = stack.psql(f"SELECT sum(n_ticks) FROM tick_batch WHERE trial_id = {visit.first_trial}")
    assert int(ticks) == int(stored) > 0


def test_the_trials_websocket_outlives_the_proxys_timeouts(stack: Stack, visit: Visit):
    """The practice trial after the tutorial ran on its input socket past the proxy's 10 s
    header and body timeouts until the bot left; then the server interrupted it."""
    ((reached, outcome),) = stack.psql(
        "SELECT max(b.t_last), t.outcome FROM trial t JOIN tick_batch b ON b.trial_id = t.id"
        f" WHERE t.id = {visit.held_trial} GROUP BY t.outcome"
    )
    assert float(reached) >= HELD_OPEN_S
    assert outcome == "interrupted"
