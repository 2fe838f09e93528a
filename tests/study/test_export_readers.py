"""The bundle read by R and by PSPP (GNU's SPSS) as they are: every file, every column
with the codebook's type. Each test is skipped where its program is not installed
(Debian: r-base-core, pspp), except under CI (CI=true), which installs both
(dev.py's system packages): there a missing program fails the test."""

import csv
import os
import re
import shutil
import subprocess

import pytest
from sqlmodel import Session

from study.export import FILES, write_bundle
from tests.study.export_data import make_study

READ_IN_R = r"""
dir <- commandArgs(trailingOnly = TRUE)[1]
codebook <- read.csv(file.path(dir, "codebook.csv"), na.strings = "", encoding = "UTF-8")
for (file in unique(codebook$file)) {
  columns <- codebook[codebook$file == file, ]
  frame <- read.csv(file.path(dir, file), na.strings = "", encoding = "UTF-8", check.names = FALSE)
  if (!identical(names(frame), columns$column)) stop(paste(file, ": columns", toString(names(frame))))
  for (i in seq_len(nrow(columns))) {
    x <- frame[[columns$column[i]]]
    if (all(is.na(x))) next
    ok <- switch(columns$type[i],
      integer = is.numeric(x) && all(x == round(x), na.rm = TRUE),
      number = is.numeric(x),
      boolean = is.numeric(x) && all(x %in% c(0, 1, NA)),
      datetime = !anyNA(as.POSIXct(x[!is.na(x)], format = "%Y-%m-%dT%H:%M:%SZ", tz = "UTC")),
      text = is.character(x) || is.logical(x) || is.numeric(x))
    if (!ok) stop(paste(file, columns$column[i], "is not", columns$type[i], ":", class(x)))
  }
  cat(file, nrow(frame), "\n")
}
trials <- read.csv(file.path(dir, "trials.csv"), na.strings = "", colClasses = c(seed = "character"))
cat("seed", trials$seed[1], "\n")
participants <- read.csv(file.path(dir, "participants.csv"), na.strings = "")
cat("gender", participants$gender[1], "\n")
"""


def rows_in(bundle, file):
    with open(bundle / file, encoding="utf-8", newline="") as stream:
        return list(csv.reader(stream))


def require(program, package):
    """Skip the test, saying why, when ``program`` is not installed; under CI fail
    instead: there it is installed, and the test must run."""
    if shutil.which(program) is not None:
        return
    message = f"{program} is not installed (Debian: {package})"
    if os.environ.get("CI") == "true":
        pytest.fail(
            f"{message}; CI installs it (dev.py's system packages), so this test must run", pytrace=False
        )
    pytest.skip(message)


@pytest.fixture
def r_installed():
    require("Rscript", "r-base-core")


@pytest.fixture
def pspp_installed():
    require("pspp", "pspp")


@pytest.fixture
def bundle(engine, tmp_path):
    with Session(engine) as session:
        made = make_study(session)
        write_bundle(session, made.study.id, tmp_path / "bundle")
    return tmp_path / "bundle"


def test_r_reads_every_file_with_the_codebooks_types(r_installed, bundle):
    script = bundle.parent / "read.R"
    script.write_text(READ_IN_R)
    result = subprocess.run(
        ["Rscript", str(script), str(bundle)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    counted = dict(re.findall(r"^(\S+\.csv) (\d+) $", result.stdout, flags=re.MULTILINE))
    assert {file: int(n) for file, n in counted.items()} == {
        file: len(rows_in(bundle, file)) - 1 for file in FILES
    }
    header, first, *_ = rows_in(bundle, "trials.csv")
    assert f"seed {first[header.index('seed')]} " in result.stdout, "every digit of the seed, read as text"
    assert "gender NA, in my words" in result.stdout, "text that looks like a missing value stays text"


def test_spss_syntax_reads_every_file_into_a_sav_file_without_a_warning(pspp_installed, bundle):
    result = subprocess.run(["pspp", "spss.sps"], cwd=bundle, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "warning" not in result.stdout + result.stderr
    assert "error" not in result.stdout + result.stderr
    check = bundle.parent / "count.sps"
    check.write_text(
        "".join(f"GET FILE='{bundle / file.replace('.csv', '.sav')}'.\nSHOW N.\n" for file in FILES)
    )
    counted = subprocess.run(["pspp", str(check)], capture_output=True, text=True, timeout=120)
    cases = [int(n) for n in re.findall(r"N is (\d+)", counted.stdout)]
    assert cases == [len(rows_in(bundle, file)) - 1 for file in FILES]
