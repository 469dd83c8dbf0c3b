"""The test oracles, public: brute-force enumeration of a ray's posterior (:mod:`~ism.oracles.bruteforce`)
and the exact scan update in plain NumPy (:mod:`~ism.oracles.reference`)."""
