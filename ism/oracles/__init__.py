"""The test oracles, public: brute-force enumeration of a ray's posterior (:mod:`~ism.oracles.bruteforce`),
the exact scan update in plain NumPy (:mod:`~ism.oracles.reference`) and the benchmark's seeded scan
cases (:mod:`~ism.oracles.scan_cases`)."""
