"""`python -m jedi` is the `jedi` command."""


from jedi.cli.main import console

console()
