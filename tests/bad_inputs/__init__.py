"""The bad-input corpus (issue 11): files and options a hostile or careless user gives every
command. ``corpus.build(root)`` writes the bad files (and the good world they are edits of)
under ``root`` and returns the cases; ``tests/test_hardening_corpus.py`` runs each one."""
