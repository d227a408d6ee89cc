"""The benchmark of issue 4: scenarios, the learners' common setup, the runner, the store."""
