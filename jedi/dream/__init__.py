"""`jedi dream`: the world model's imagination from real replay contexts, as pictures and numbers."""
