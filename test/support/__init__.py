"""Code the tests share (fixtures live in conftest.py): import it as ``support.<module>``."""
