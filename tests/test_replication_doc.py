"""docs/paper-replication.md must show exactly what `python -m doe.replication` prints."""

from pathlib import Path

from doe.replication import tables


def test_replication_page_is_current():
    page = (Path(__file__).resolve().parents[1] / "docs" / "paper-replication.md").read_text(encoding="utf-8")
    assert tables() in page
