"""Regenerate the schema tables of docs/datasets.md from schemas/*.json (run after changing a schema)."""

from pathlib import Path

from wmlabel import dataset as wds

doc = Path(__file__).with_name("datasets.md")
head = doc.read_text().split("## Schemas")[0]
doc.write_text(head + "## Schemas\n\n" + "\n".join(wds.schema_markdown(k) for k in wds.SCHEMA_KINDS))
