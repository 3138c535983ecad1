"""Checks that a spindle output opens in pyarrow and polars with its documented schema.

usage: check_outputs.py TABLE.parquet SCHEMA_JSON   (SCHEMA_JSON from `spindle schema NAME --json`)
"""
import json
import sys

import polars as pl
import pyarrow.parquet as pq

TYPES = {"string": ("string", pl.String), "float64": ("double", pl.Float64),
         "int64": ("int64", pl.Int64), "bool": ("bool", pl.Boolean)}

path, schema = sys.argv[1], json.loads(sys.argv[2])
table = pq.read_table(path)
meta = table.schema.metadata or {}
assert meta.get(b"spindle.table", b"").decode() == schema["name"], meta
assert meta.get(b"spindle.schema_version", b"").decode() == str(schema["version"]), meta
assert table.schema.names == [c["name"] for c in schema["columns"]], table.schema.names
for col in schema["columns"]:
    arrow_type, polars_type = TYPES[col["type"]]
    assert str(table.schema.field(col["name"]).type) == arrow_type, (col, table.schema)
df = pl.read_parquet(path)
assert df.columns == table.schema.names
for col in schema["columns"]:
    assert df.schema[col["name"]] == TYPES[col["type"]][1], (col, df.schema)
print(f"{path}: {table.num_rows} rows, schema ok")
