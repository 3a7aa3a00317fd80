"""The checkout's scripts: benchmarks, parity with DIAMOND, faults and soaks, docs checks, run analysis (docs/tools.md)."""
