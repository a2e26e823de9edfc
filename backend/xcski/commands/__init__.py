"""CLI sub-commands: one module per command family, each exposing ``register(subparsers)``.

``xcski.cli`` imports every module listed in ``COMMAND_MODULES`` so a new command is one new file
plus one line here.
"""

COMMAND_MODULES: tuple[str, ...] = (
    "xcski.commands.server",
    "xcski.commands.inspect",
    "xcski.commands.simulate",
    "xcski.commands.dtw",
    "xcski.commands.poles",
    "xcski.commands.demo",
    "xcski.commands.upload",
)
