"""Stream continuity (railvib.monitoring.continuity) on constructed chunk sequences whose counts are known."""
import json

from hypothesis import given, settings, strategies as st

from railvib.monitoring.continuity import StreamContinuity

FS, N = 1000.0, 50          # 50 ms chunks


def feed(c, run_id, seqs, t_first=100.0, first_seq=0, **kw):
    """Chunks of one run: sequence k starts at t_first + (k - first_seq) · 50 ms."""
    for k in seqs:
        c.add(run_id, k, t_first + (k - first_seq) * N / FS, N, FS, **kw)


def test_transport_loss_duplicates_and_device_gaps():
    c = StreamContinuity()
    feed(c, 7, [0, 1, 2, 5, 6, 6, 7])           # 3, 4 lost; 6 twice
    c.add(7, 8, 100.0 + 8 * 0.05, N, FS, flags=1, gap_samples=12)
    s = c.summary()
    assert (s["expected"], s["held"], s["lost_in_transport"], s["duplicates"]) == (9, 7, 2, 1)
    assert (s["device_gaps"], s["device_gap_samples"], s["restarts"], s["lost_across_restarts"]) == (1, 12, 0, 0)
    assert s["completeness"] == 7 / 9 and s["received"] == 8


def test_a_driver_restart_counts_the_chunks_lost_while_it_was_down_from_the_sample_clock():
    c = StreamContinuity()
    feed(c, 11, range(100))                      # 100.0 … 105.0 s
    # down 1.9 s: the new run starts at 106.9 s with sequence 0 again
    feed(c, 22, range(60), t_first=106.9)
    s = c.summary()
    assert s["restarts"] == 1 and s["duplicates"] == 0
    assert s["lost_across_restarts"] == 38 and abs(s["lost_across_restarts_s"] - 1.9) < 1e-9
    assert s["expected"] == 100 + 60 + 38 and s["held"] == 160
    assert s["completeness"] == 160 / 198
    # a gap that is not a whole number of chunks rounds up (a part of a chunk is a lost chunk)
    c2 = StreamContinuity()
    feed(c2, 1, range(10))
    feed(c2, 2, range(5), t_first=100.5 + 0.071)
    assert c2.summary()["lost_across_restarts"] == 2


def test_restart_that_goes_back_in_time_is_an_overlap_not_a_loss():
    c = StreamContinuity()
    feed(c, 1, range(40))                        # 100 … 102 s
    feed(c, 2, range(40))                        # again from 100 s (a file replayed from its start)
    s = c.summary()
    assert s["lost_across_restarts"] == 0 and abs(s["overlap_s"] - 2.0) < 1e-9 and s["expected"] == 80


def test_dropped_claimed_and_the_record_round_trip():
    rec = StreamContinuity()                      # what a recorder saw
    feed(rec, 5, range(0, 10))
    feed(rec, 5, range(10, 14), stored=False)     # could not write these
    assert rec.add(5, 3, 100.15, N, FS) == "duplicate"
    rec.unstore([(5, 9)])                         # in the chunk that never reached the disk
    s = rec.summary()
    assert (s["held"], s["dropped_by_recorder"], s["expected"]) == (9, 5, 14)
    state = json.loads(json.dumps(rec.state()))
    # bag info: the files hold 0…5 (the file was cut after them)
    files = StreamContinuity()
    feed(files, 5, range(6))
    files.merge(state)
    s = files.summary()
    assert (s["held"], s["expected"], s["dropped_by_recorder"], s["missing_from_files"], s["lost_in_transport"]) \
        == (6, 14, 5, 3, 0)
    # a resumed recorder takes the record as held: the old chunks are not written twice
    resumed = StreamContinuity()
    resumed.merge(state, held_as="held")
    assert resumed.holds(5, 8) and not resumed.holds(5, 9)
    assert resumed.add(5, 9, 100.45, N, FS) == "new" and resumed.summary()["dropped_by_recorder"] == 4


@settings(deadline=None, max_examples=60)
@given(st.lists(st.integers(0, 200), min_size=1, max_size=300), st.randoms(use_true_random=False))
def test_any_arrival_order_gives_the_same_counts(seqs, rnd):
    a, b = StreamContinuity(), StreamContinuity()
    feed(a, 3, seqs)
    shuffled = list(seqs)
    rnd.shuffle(shuffled)
    feed(b, 3, shuffled)
    sa, sb = a.summary(), b.summary()
    assert sa == sb
    distinct = set(seqs)
    assert sa["held"] == len(distinct) and sa["duplicates"] == len(seqs) - len(distinct)
    assert sa["expected"] == max(seqs) - min(seqs) + 1
    assert sa["lost_in_transport"] == sa["expected"] - len(distinct)


def test_fast_path_is_reported_only_for_the_next_chunk_of_the_latest_run():
    c = StreamContinuity()
    assert c.add(1, 0, 0.0, N, FS) == "new"
    assert c.add(1, 1, 0.05, N, FS) == "next"
    assert c.add(1, 3, 0.15, N, FS) == "new"
    assert c.add(2, 0, 0.3, N, FS) == "new"
    assert c.add(1, 4, 0.2, N, FS) == "new"      # the old run again, interleaved


def _state(c):
    return (c.state(), c.summary(), c.received, c.duplicates, c.device_gaps, c.device_gap_samples,
            None if c._latest is None else c._latest.run_id)


@settings(deadline=None, max_examples=80)
@given(st.lists(st.lists(st.tuples(st.sampled_from([0, 1, 2**64 - 1]), st.integers(0, 60), st.sampled_from([0, 0, 1]),
                                   st.sampled_from([N, N, 20])), max_size=40), min_size=1, max_size=6),
       st.booleans(), st.integers(2**63 - 30, 2**63 + 30))
def test_add_many_is_add_one_by_one(batches, consecutive, base):
    """Batches of chunks (runs, sequences with gaps and repeats, device gaps, other sizes) or of
    runs that continue their sequence (the bulk path; sequences about 2**63 as well), after a
    stored record: the same state through add_many as through add."""
    a, b = StreamContinuity(), StreamContinuity()
    rec = [{"run_id": 1, "first_sequence": 0, "first_stamp_s": 0.0, "last_sequence": 9, "end_stamp_s": 0.5,
            "chunk_samples": N, "sample_rate_hz": FS, "held": [[0, 4]], "dropped": [[5, 6]]}]
    if not consecutive:
        a.merge(rec)
        b.merge(rec)
    seq = {}
    for chunks in batches:
        if consecutive:   # one run, each batch continuing it
            rid = chunks[0][0] if chunks else 0
            chunks = [(rid, seq.get(rid, base) + k, 0, n) for k, (_r, _s, _f, n) in enumerate(chunks)]
            if chunks:
                seq[rid] = chunks[-1][1] + 1
        cols = [[rid for rid, *_ in chunks], [s for _, s, _, _ in chunks], [s * N / FS for _, s, _, _ in chunks],
                [n for *_, n in chunks], [FS] * len(chunks), [f for _, _, f, _ in chunks],
                [3 * f for _, _, f, _ in chunks]]
        for k in range(len(chunks)):
            a.add(*[col[k] for col in cols])
        b.add_many(*cols)
        assert _state(a) == _state(b)
