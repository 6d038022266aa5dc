"""The ``saltation`` console script: salt_core's commands plus the YADE commands of yade_scenes.

It lives here, at the top of the import chain (comparisons -> yade_scenes -> salt_core), so that salt_core never
imports the packages above it.
"""

import sys


def main(argv=None):
    try:
        import comparisons.config  # noqa: F401 - declares the report's config sections to salt_core's commands
        from comparisons.compare import register as register_compare
        from comparisons.report import register as register_report
        from comparisons.sweep import register as register_sweep
        from salt_core.cli import build_parser, run
        from yade_scenes.commands import register as register_yade
    except KeyboardInterrupt:   # Ctrl-C while the packages load: nothing has started
        print("saltation: interrupted (Ctrl-C); nothing was written", file=sys.stderr)
        sys.exit(130)
    sys.exit(run(argv, build_parser(extra_commands=(register_yade, register_report, register_sweep,
                                                                  register_compare))))


if __name__ == "__main__":
    main()
