"""The Python chapter's example is python/examples/from_python.py, word for word (CI runs the
file)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_python_chapters_example_is_the_example_file():
    chapter = (ROOT / "docs" / "book" / "src" / "python.md").read_text(encoding="utf-8")
    example = (ROOT / "python" / "examples" / "from_python.py").read_text(encoding="utf-8")
    assert f"```python\n{example}```" in chapter
