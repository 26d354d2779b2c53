"""The ``fem-app`` command: one subcommand per pipeline stage."""
import sys
def main(argv=None):
    print("fem-app: under construction"); return 0
