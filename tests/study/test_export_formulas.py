"""Text cells neutralised against spreadsheet formulas (OWASP's CSV injection advice):
no neutralised cell begins with a formula's first character, and dropping one leading
quote gives the text back, whatever it is."""

from hypothesis import given
from hypothesis import strategies as st

from study.export.formulas import neutralised, restored

OWASP_STARTS = "=+-@\t\r"
"""The characters OWASP's CSV injection page says a cell must not begin with."""


@given(st.sampled_from([*OWASP_STARTS, "'", "a", "1", " "]), st.text())
def test_a_neutralised_cell_never_begins_a_formula_and_reads_back_exactly(first, rest):
    text = first + rest
    cell = neutralised(text)
    assert not cell.startswith(tuple(OWASP_STARTS))
    assert restored(cell) == text


@given(st.text())
def test_text_that_begins_no_formula_and_no_quote_is_left_as_it_is(text):
    if not text.startswith((*OWASP_STARTS, "'")):
        assert neutralised(text) == text


def test_each_formula_start_gets_one_quote():
    for start in OWASP_STARTS:
        assert neutralised(f"{start}SUM(A1)") == f"'{start}SUM(A1)"
