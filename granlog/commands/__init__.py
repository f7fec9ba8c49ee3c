"""Sub-commands of the ``granlog`` CLI; each defines HELP, add_arguments and main."""
