"""The benchmark harness: interpreted against compiled, the machine's measured limit, peers."""
