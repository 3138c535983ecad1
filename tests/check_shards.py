"""Checks with DuckDB that a sharded run's Hive-partitioned tables equal the
single run's tables row for row (as multisets: EXCEPT ALL both ways).

usage: check_shards.py SINGLE_OUT_DIR SHARDED_OUT_DIR
"""
import pathlib
import sys

import duckdb

single, sharded = (pathlib.Path(a) for a in sys.argv[1:3])
tables = sorted(p.stem for p in single.glob("*.parquet"))
assert tables, f"no tables in {single}"
con = duckdb.connect()
for table in tables:
    one = f"SELECT * FROM read_parquet('{single / table}.parquet')"
    union = (
        f"SELECT * EXCLUDE (shard) FROM read_parquet('{sharded / table}/*/*.parquet', hive_partitioning = true)"
    )
    shards = con.execute(
        f"SELECT count(DISTINCT shard) FROM read_parquet('{sharded / table}/*/*.parquet', hive_partitioning = true)"
    ).fetchone()[0]
    n_one = con.execute(f"SELECT count(*) FROM ({one})").fetchone()[0]
    n_union = con.execute(f"SELECT count(*) FROM ({union})").fetchone()[0]
    missing = con.execute(f"SELECT count(*) FROM ({one} EXCEPT ALL {union})").fetchone()[0]
    extra = con.execute(f"SELECT count(*) FROM ({union} EXCEPT ALL {one})").fetchone()[0]
    assert (n_one, missing, extra) == (n_union, 0, 0), (table, n_one, n_union, missing, extra)
    print(f"{table}: {n_one} rows equal ({shards} shard files with rows)")
