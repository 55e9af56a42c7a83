"""The benchmark harness behind bench/run.py: build, peers, Google Benchmark runs, tables and
the Markdown report (docs/benchmarks.md, from the template bench/notes.md.in)."""
