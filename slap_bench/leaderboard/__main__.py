"""``python -m slap_bench.leaderboard``: schema, validate, convert, stats, certify, merge and render submissions.

Exit codes: 0 on success (every file valid, certificate passed), 2 otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EXIT_OK = 0
EXIT_INVALID = 2


def _err(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def cmd_schema(args: argparse.Namespace) -> int:
    from slap_bench.leaderboard.schema import json_schema_text

    sys.stdout.write(json_schema_text())
    return EXIT_OK


def cmd_validate(args: argparse.Namespace) -> int:
    from slap_bench.leaderboard.registry import derive_track
    from slap_bench.leaderboard.validate import validate_file

    ok = True
    for path in args.files:
        report = validate_file(path)
        for issue in report.errors:
            print(issue)
        if report.dropped:
            print(f"{path}: ... and {report.dropped} more error(s)")
        if not args.quiet:
            for issue in report.warnings:
                print(f"{issue} (warning)")
        if report.valid:
            sub = report.submission
            episodes = sum(len(r.episodes) for r in sub.runs)  # type: ignore[union-attr]
            print(
                f"{path}: valid ({sub.method.name}, {sub.benchmark.env}/{sub.protocol.eval_split}, "  # type: ignore[union-attr]
                f"{len(sub.runs)} run(s), {episodes} episodes, "  # type: ignore[union-attr]
                f"track {derive_track(sub.method.uses.model_dump())})"
            )  # type: ignore[union-attr]
        else:
            ok = False
            print(f"{path}: INVALID ({len(report.errors) + report.dropped} error(s))")
    return EXIT_OK if ok else EXIT_INVALID


def _write_new(path: Path, data: dict) -> None:
    from slap_bench.io import atomic_write_json

    if path.exists():
        raise FileExistsError(f"{path} exists; not overwriting it (choose another name)")
    atomic_write_json(path, data)


def cmd_convert(args: argparse.Namespace) -> int:
    from slap_bench.leaderboard.convert import ConversionError, convert_legacy
    from slap_bench.leaderboard.loading import LoadError, load_json
    from slap_bench.leaderboard.validate import validate_data

    try:
        new = convert_legacy(load_json(args.file))
    except (LoadError, ConversionError) as exc:
        _err(f"{args.file}: {exc}")
        return EXIT_INVALID
    report = validate_data(new, str(args.output or args.file))
    if report.submission is None:  # the converted file does not even match the schema: write nothing
        for issue in report.errors:
            print(issue, file=sys.stderr)
        _err(f"{args.file}: the converted file does not match the schema; nothing written")
        return EXIT_INVALID
    if args.output is None:
        sys.stdout.write(json.dumps(new, indent=2) + "\n")
    else:
        try:
            _write_new(args.output, new)
        except FileExistsError as exc:
            _err(str(exc))
            return EXIT_INVALID
        print(f"wrote {args.output}")
    for issue in report.errors:  # e.g. a custom split: a valid file, but not a leaderboard submission
        print(f"note: {issue}", file=sys.stderr)
    return EXIT_OK


def cmd_stats(args: argparse.Namespace) -> int:
    from slap_bench.leaderboard.stats import summarize
    from slap_bench.leaderboard.validate import validate_file

    reference = None
    if args.reference is not None:
        ref_report = validate_file(args.reference)
        if ref_report.submission is None:
            for issue in ref_report.errors:
                print(issue, file=sys.stderr)
            return EXIT_INVALID
        reference = ref_report.submission
    out, ok = [], True
    for path in args.files:
        report = validate_file(path)
        if report.submission is None:
            ok = False
            for issue in report.errors:
                print(issue, file=sys.stderr)
            continue
        for issue in report.errors:
            print(f"{issue} (the file is not a valid submission)", file=sys.stderr)
        ok = ok and report.valid
        out.append({"file": str(path), **summarize(report.submission, reference)})
    print(json.dumps(out, indent=2))
    return EXIT_OK if ok else EXIT_INVALID


def cmd_certify(args: argparse.Namespace) -> int:
    from slap_bench.io import atomic_write_json
    from slap_bench.leaderboard.certificate import certify, with_certificate
    from slap_bench.leaderboard.loading import LoadError, load_json
    from slap_bench.leaderboard.validate import validate_data

    if args.output is not None and args.in_place:
        _err("use either -o/--output or --in-place, not both")
        return EXIT_INVALID
    if args.output is not None and args.output.exists():
        _err(f"{args.output} exists; not overwriting it (use --in-place to certify a file in place)")
        return EXIT_INVALID
    try:
        data = load_json(args.file)
    except LoadError as exc:
        _err(f"{args.file}: [{exc.rule}] {exc.message}")
        return EXIT_INVALID
    report = validate_data(data, str(args.file))
    if report.submission is None:
        for issue in report.errors:
            print(issue, file=sys.stderr)
        _err(f"{args.file}: does not match the schema; not certified")
        return EXIT_INVALID
    try:
        cert = certify(data, args.sample, args.seed)
    except KeyError as exc:
        _err(f"{args.file}: {exc.args[0]}")
        return EXIT_INVALID
    for e in cert.episodes:
        status = "ok" if e.passed else "FAILED " + ", ".join(e.failed_checks)
        print(
            f"runs[{e.run_index}].episodes[{e.episode_index}] "
            f"(train seed {e.train_seed}, task {e.task_seed}, "
            f"{e.num_actions} actions, success {e.recorded_success} -> {e.replayed_success}): {status}"
        )
    print(
        f"{args.file}: certificate {'PASSED' if cert.passed else 'FAILED'} "
        f"({cert.sample_size} of {cert.population} episodes, sample seed {cert.sample_seed})"
    )
    target = args.file if args.in_place else args.output
    if target is not None:
        atomic_write_json(target, with_certificate(data, cert))
        print(f"wrote {target}")
    else:
        print("(dry run: pass -o NEW.json or --in-place to store the certificate)")
    return EXIT_OK if cert.passed else EXIT_INVALID


def cmd_merge(args: argparse.Namespace) -> int:
    from slap_bench.leaderboard.merge import MergeError, merge_submissions
    from slap_bench.leaderboard.validate import validate_data, validate_file

    if args.output.exists():
        _err(f"{args.output} exists; not overwriting it (choose another name)")
        return EXIT_INVALID
    sources = []
    for path in args.files:
        report = validate_file(path)
        if not report.valid:
            for issue in report.errors:
                print(issue, file=sys.stderr)
            _err(f"{path}: not a valid submission; nothing merged")
            return EXIT_INVALID
        sources.append(report.data)
    command = " ".join(["python -m slap_bench.leaderboard merge", *map(str, args.files), "-o", str(args.output)])
    try:
        merged = merge_submissions(sources, [str(p) for p in args.files], command)
        report = validate_data(merged, str(args.output))
        if not report.valid:  # a rule over all runs together: write nothing
            for issue in report.errors:
                print(issue, file=sys.stderr)
            raise MergeError(f"{args.output}: the merged submission is not valid; nothing written")
        _write_new(args.output, merged)
    except (MergeError, FileExistsError) as exc:
        _err(str(exc))
        return EXIT_INVALID
    seeds = [r["train_seed"] for r in merged["runs"]]
    print(f"wrote {args.output} (training seeds {seeds}; uncertified: run certify on it)")
    return EXIT_OK


def cmd_render(args: argparse.Namespace) -> int:
    from slap_bench.leaderboard.render import render

    readme, rejected = render(args.root, plots=not args.no_plots)
    print(f"wrote {readme}" + (f" ({len(rejected)} rejected file(s))" if rejected else ""))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m slap_bench.leaderboard", description=__doc__.split("\n\n")[0]
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("schema", help="print the JSON Schema of submissions (v1)")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("validate", help="validate submission files (exit 0 if all valid, 2 otherwise)")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")
    p.add_argument("-q", "--quiet", action="store_true", help="do not print warnings")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("convert", help="convert a slap_bench.results/v1 file to a submission")
    p.add_argument("file", type=Path, metavar="OLD.json")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        metavar="NEW.json",
        help="write here (must not exist); default: stdout",
    )
    p.set_defaults(func=cmd_convert)

    p = sub.add_parser("stats", help="print the recomputed statistics of submission files as JSON")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")
    p.add_argument(
        "--reference", type=Path, default=None, help="Pure Planning submission for relative path length"
    )
    p.set_defaults(func=cmd_stats)

    p = sub.add_parser(
        "certify", help="replay a seeded sample of episodes and record a determinism certificate"
    )
    p.add_argument("file", type=Path, metavar="FILE")
    p.add_argument(
        "--sample", type=int, default=10, metavar="K", help="episodes to replay (0 = all; default 10)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        metavar="NEW.json",
        help="write the certified submission here (must not exist)",
    )
    p.add_argument("--in-place", action="store_true", help="add the certificate to FILE itself (atomic)")
    p.set_defaults(func=cmd_certify)

    p = sub.add_parser(
        "merge", help="combine submissions that differ only in their training seeds (one run each, say) into one"
    )
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="NEW.json", help="write here (must not exist)")
    p.set_defaults(func=cmd_merge)

    p = sub.add_parser("render", help="write leaderboards/README.md and the plots")
    p.add_argument("--root", type=Path, default=Path("leaderboards"))
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=cmd_render)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
