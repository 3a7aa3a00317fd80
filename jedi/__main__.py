"""`python -m jedi` is the `jedi` command."""


from jedi.cli import console

console()
