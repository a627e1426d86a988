"""How fast rec.impacts() delivers rows into a Polars DataFrame, against pl.read_parquet of
the same table exported, alternating runs in one session.

    python crates/sonopeen-py/benches/impacts.py RECORDING [REPEATS]

Make the recording uncompressed for the fastest replay (`sonopeen run … --uncompressed`, or
`sonopeen repack FILE --uncompressed --out OUT`)."""

import os
import sys
import tempfile
import time

import polars as pl

import sonopeen


def main():
    path = sys.argv[1]
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    rec = sonopeen.open(path)
    info = rec.info
    print(f"{path}: {info['collisions']:,} events, {info['file_bytes'] / 1e9:.2f} GB, {info['compression']}")
    with tempfile.TemporaryDirectory() as tmp:
        parquet = os.path.join(tmp, "impacts.parquet")
        rec.impacts().write_parquet(parquet)
        print(f"the impacts table as Parquet: {os.path.getsize(parquet) / 1e6:.0f} MB")
        for k in range(repeats):
            t = time.perf_counter()
            df = rec.impacts()
            replay = time.perf_counter() - t
            rows = df.height
            del df
            t = time.perf_counter()
            df = pl.read_parquet(parquet)
            read = time.perf_counter() - t
            assert df.height == rows
            del df
            print(
                f"run {k + 1}: rec.impacts() {rows:,} rows in {replay:.2f} s ({rows / replay / 1e6:.2f} M rows/s, "
                f"{info['collisions'] / replay / 1e6:.1f} M events/s replayed); pl.read_parquet {read:.2f} s "
                f"({rows / read / 1e6:.1f} M rows/s); ratio {replay / read:.1f}"
            )


if __name__ == "__main__":
    main()
