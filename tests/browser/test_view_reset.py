"""The live page's "Reset view" (issue 18, item 4) in Debian's headless Chromium, on a
server and a page of its own: beside another live page drawing its views in software,
this page's view was slowed, lowered and reloaded mid-test (tests/browser/test_views.py
holds the other view tests)."""

import pytest

from tests.browser.test_views import live_page, turned_and_reset

pytestmark = pytest.mark.view3d  # one at a time, after the other tests (dev.py test)


@pytest.mark.xfail(
    strict=False,
    reason=(
        "known, not yet understood (issue 18's note): about one run in two here, since "
        "session 8, a drag does not turn the seat's view or Reset view does not bring it back"
    ),
)
def test_reset_view_puts_the_turned_seat_view_back(browser, server):
    with live_page(browser, server) as (page, _):
        turned_and_reset(page)
