"""The commands of ``snowcover``: one module each, with ``HELP``, ``add_arguments(parser)``
and ``run(args)`` (None or an exit status), in the order ``--help`` lists them.
``common`` declares the options they share and builds the Job they work on.

A new command is a module here, imported below, and a line in COMMANDS. Each module
imports what is heavy (trimesh, moderngl, the viewer's toolkit) only inside ``run``, so
importing them all for ``--help`` needs none of it.
"""

from . import animate, bench, capture, dataset, demo, drive, export, lidar, photo, render, validate, view

#: The dispatch table: each command's name -> its module, in the order ``--help`` lists them.
COMMANDS = {"render": render, "photo": photo, "capture": capture, "export": export, "lidar": lidar, "drive": drive,
            "view": view,
            "bench": bench, "dataset": dataset, "validate": validate, "animate": animate, "demo": demo}
