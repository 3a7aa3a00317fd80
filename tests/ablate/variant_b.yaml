# A test variant for `jedi ablate` (tests/ablate): its own method name and one small numeric change.
model:
  method: JEDI-b
  actor_critic: {entropy_weight: 0.002}
