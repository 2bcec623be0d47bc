name: rapid   # fast at 1/120 s steps: faster, changes outcomes (docs/fidelity.md)
