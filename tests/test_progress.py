"""Progress on long work (railvib/progress.py): a line per tenth off a terminal, whatever the steps
the loop reports; ``railvib analyze BAG`` over a large bag and ``railvib bag recover`` show it."""
from __future__ import annotations

import io
import pathlib
import sys

from hypothesis import given, settings, strategies as st

from railvib.progress import Progress

ROOT = pathlib.Path(__file__).resolve().parents[1]


@settings(deadline=None, max_examples=60)
@given(total=st.integers(1, 5000), stride=st.integers(1, 97))
def test_a_line_per_tenth_and_the_last_whatever_the_stride(total, stride):
    out = io.StringIO()
    bar = Progress(total, out, "job", "items")
    for k in range(stride, total + stride, stride):
        bar(k)
    counts = [min(k, total) for k in range(stride, total + stride, stride)]
    # for each tenth j, the first count that reaches it (j/10 of the total), each once
    want = sorted({next(c for c in counts if 10 * c >= j * total) for j in range(1, 11)})
    assert out.getvalue().splitlines() == [f"job: {c}/{total} items" for c in want]


def test_analyze_of_a_large_bag_shows_a_line_per_tenth_of_its_chunks(tmp_path):
    sys.path.insert(0, str(ROOT / "bench"))
    from replay import write_bag
    from railvib.analyze import analyze_bag
    from railvib.evaluation import EvaluationSettings
    from mcap.reader import make_reader     # the chunk count from an independent reader
    bag = tmp_path / "bag"
    write_bag(str(bag), 0.1, seed=1)
    n = 0
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            summ = make_reader(fh).get_summary()
            n += sum(c for cid, c in summ.statistics.channel_message_counts.items()
                     if summ.channels[cid].topic.startswith("/railvib/sensors/"))
    out = io.StringIO()
    analyze_bag(bag, EvaluationSettings(), progress=out, progress_min_chunks=1)
    lines = out.getvalue().splitlines()
    assert lines == [f"analyze: {-(-k * n // 10)}/{n} chunks" for k in range(1, 11)]
    quiet = io.StringIO()
    analyze_bag(bag, EvaluationSettings(), progress=quiet, progress_min_chunks=n + 1)
    assert quiet.getvalue() == ""


def test_advance_in_batches_draws_the_lines_of_every_count():
    """Progress.advance over batches gives the lines that calling it with every count gives."""
    from railvib.progress import Progress
    for total, batches in ((480, [480]), (1000, [7, 300, 301, 999, 1000]), (37, [5, 36, 37]), (5000, [2500, 5000])):
        one, many = io.StringIO(), io.StringIO()
        a, b = Progress(total, one, "job", "items"), Progress(total, many, "job", "items")
        for c in range(1, total + 1):
            a(c)
        for c in batches:
            b.advance(c)
        assert many.getvalue() == one.getvalue() and one.getvalue()
