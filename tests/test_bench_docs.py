"""The detection bench's full run rewrites docs/detection.md's tables but keeps the sections
each round writes by hand above them."""

from __future__ import annotations

from bench.bench_detection_real import FIRST_TABLE, with_notes_kept


def test_a_full_run_keeps_the_hand_written_notes(tmp_path):
    doc = tmp_path / "detection.md"
    doc.write_text("\n".join(["# Title", "", "old intro", "", "## This round", "a note", "",
                              FIRST_TABLE, "", "old table", "Whole run: 9 s.", ""]))
    generated = ["# Title", "", "new intro", "", FIRST_TABLE, "", "new table",
                 "Whole run: 1 s.", ""]
    out = with_notes_kept(doc, generated)
    assert out == ["# Title", "", "new intro", "", "## This round", "a note", "", FIRST_TABLE,
                   "", "new table", "Whole run: 1 s.", ""]


def test_a_first_run_or_a_document_without_notes_is_the_generated_one(tmp_path):
    generated = ["# Title", "", FIRST_TABLE, "table"]
    assert with_notes_kept(tmp_path / "absent.md", generated) == generated
    doc = tmp_path / "plain.md"
    doc.write_text("\n".join(["# Title", FIRST_TABLE, "old"]))
    assert with_notes_kept(doc, generated) == generated
