"""Compare two WGPU_TEX_IMAGE_LOG files (tests/conftest.py) image by image: every render
of the test suite, keyed by test id and its index within the test. Exit 1 on any
difference. Usage: python scripts/compare_image_logs.py BEFORE.jsonl AFTER.jsonl"""
import json
import sys


def load(path):
    out = {}
    with open(path) as f:
        for line in f:
            test, index, shape, dtype, digest = json.loads(line)
            out.setdefault((test, index), set()).add((tuple(shape), dtype, digest))
    return out


def main(before_path, after_path):
    before, after = load(before_path), load(after_path)
    common = sorted(set(before) & set(after))
    differ = [k for k in common if before[k] != after[k]]
    print(f"{len(before)} renders before, {len(after)} after, {len(common)} in both; "
          f"{len(common) - len(differ)} bit-identical, {len(differ)} differ")
    for k in differ:
        print("  differs:", k)
    for name, only in (("before", set(before) - set(after)), ("after", set(after) - set(before))):
        for k in sorted(only):
            print(f"  only {name}:", k)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
