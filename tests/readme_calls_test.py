#!/usr/bin/python3
"""Runs every `buf curl` command of README.md against the real services and checks its answer.

The README documents the services' calls for reflection clients (grpcurl, and `buf curl` from
npm's @bufbuild/buf, a client nobody here wrote and the one that can be installed here). This
test keeps those lines true: it starts, on loopback, the programs the README's addresses stand
for, takes each `buf curl` command of a ```sh block (continuation lines joined), points its
address at the started program, runs it, and checks it:

  - each `#=> TEXT` line right below a command must appear in what the command printed (stdout
    and stderr; whitespace removed on both sides, so a one-line JSON in the README matches buf's
    indented output);
  - a command with no `#=>` line must exit 0; `#=> (fails)` means it must exit non-zero.

Addresses of the README and what serves them here:
  localhost:50051  collisiond, plaintext
  localhost:50052  planner, plaintext (batch checks on that collisiond, the box below)
  localhost:50053  machinebox, plaintext, virtual bus
  localhost:50061  collisiond, mutual TLS, with deploy/security/authz-policy.yaml
and `out/certs/` is a directory made by scripts/make-certs.sh.

Usage: readme_calls_test.py SOURCE_DIR BUILD_DIR. Exit 0 when every command passed; 1 otherwise
(each failure printed with the command, its exit code and output).
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time


def logical_sh_lines(readme):
    """The lines of the README's ```sh blocks, with their line numbers: continuations (a trailing
    backslash) and lines inside a single-quoted argument joined."""
    lines, in_sh, pending, start = [], False, "", 0
    for number, raw in enumerate(readme.splitlines(), 1):
        if raw.startswith("```"):
            in_sh = raw.strip() == "```sh" if not in_sh else False
            continue
        if not in_sh:
            continue
        if not pending:
            start = number
        if raw.endswith("\\"):
            pending += raw[:-1] + " "
            continue
        # A quoted argument (a request's JSON) may run over several lines, as in the README.
        # (Only in buf curl commands: other lines' comments have apostrophes.)
        joined = pending + raw
        if joined.lstrip().startswith("buf curl") and joined.count("'") % 2 == 1:
            pending += raw + "\n"
            continue
        lines.append((start, pending + raw))
        pending = ""
    return lines


def commands(readme):
    """[(line number, command, [expected texts])] for every `buf curl` line."""
    found = []
    for number, line in logical_sh_lines(readme):
        stripped = line.strip()
        if stripped.startswith("buf curl"):
            # A trailing "# ..." comment is commentary, not part of the command.
            command = re.sub(r"\s+#\s[^'\"]*$", "", stripped)
            found.append([number, command, []])
        elif stripped.startswith("#=>") and found:
            found[-1][2].append(stripped[3:].strip())
    return found


def start(binary, args, env=None):
    """Starts a service on port 0; returns (process, port) once it printed its address."""
    process = subprocess.Popen([binary] + args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                               text=True, env=env)
    deadline = time.time() + 60
    while time.time() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        match = re.search(r"listening on [^ ]*:(\d+)$", line.strip())
        if match:
            return process, int(match.group(1))
    process.kill()
    raise RuntimeError(f"{binary} did not print its address")


def squash(text):
    return re.sub(r"\s+", "", text)


def main():
    source, build = sys.argv[1], sys.argv[2]
    buf = os.path.join(source, "tools/grpc-clients/node_modules/.bin/buf")
    if not os.access(buf, os.X_OK):
        print(f"FAIL no buf at {buf}: run scripts/install-deps.sh (npm ci in tools/grpc-clients)")
        return 1
    readme = open(os.path.join(source, "README.md"), encoding="utf-8").read()
    found = commands(readme)
    # A README that lost its buf curl lines must not pass by running nothing.
    if len(found) < 10:
        print(f"FAIL only {len(found)} buf curl commands in README.md (expected at least 10)")
        return 1

    bin_dir = os.path.join(build, "bin")
    tmp = tempfile.mkdtemp(prefix="vrc-readme-calls-")
    processes = []
    try:
        certs = os.path.join(tmp, "certs")
        subprocess.run(["bash", os.path.join(source, "scripts/make-certs.sh"), certs], check=True)
        env = dict(os.environ, VRC_DATA_DIR=os.path.join(build, "share/vrc"))

        def run(name, args):
            process, port = start(os.path.join(bin_dir, name), args, env)
            processes.append(process)
            return port

        none = ["--metrics-listen", "none"]
        pod = run("collisiond", ["--plaintext", "--listen", "127.0.0.1:0"] + none)
        box = run("machinebox", ["--plaintext", "--listen", "127.0.0.1:0", "--can", "virtual"] + none)
        planner = run("planner", ["--plaintext", "--listen", "127.0.0.1:0", "--collision", "batch",
                                  "--collision-target", f"ipv4:127.0.0.1:{pod}",
                                  "--machinebox", f"127.0.0.1:{box}"] + none)
        tls_pod = run("collisiond", [
            "--listen", "127.0.0.1:0", "--tls-cert", f"{certs}/collisiond.pem",
            "--tls-key", f"{certs}/collisiond.key", "--tls-ca", f"{certs}/ca.pem",
            "--authz-policy", os.path.join(source, "deploy/security/authz-policy.yaml")] + none)
        ports = {"50051": pod, "50052": planner, "50053": box, "50061": tls_pod}

        failures = 0
        for number, command, expected in found:
            run_command = re.sub(r"localhost:(5005[123]|50061)",
                                 lambda m: f"localhost:{ports[m.group(1)]}", command)
            run_command = run_command.replace("out/certs/", certs + "/")
            run_command = run_command.replace("buf curl", buf + " curl", 1)
            result = subprocess.run(["bash", "-c", run_command], capture_output=True, text=True,
                                    timeout=60)
            output = result.stdout + result.stderr
            # "(fails)": the command must fail, however the client words it (a refused handshake
            # reads "unavailable" or "broken pipe" depending on which side notices first).
            must_fail = "(fails)" in expected
            texts = [e for e in expected if e != "(fails)"]
            missing = [e for e in texts if squash(e) not in squash(output)]
            if must_fail and result.returncode == 0:
                missing.append("(fails): it exited 0")
            ok = not missing and (expected or result.returncode == 0)
            where = f"README.md:{number}"
            if ok:
                print(f"ok   {where} {command[:110]}")
            else:
                failures += 1
                print(f"FAIL {where} {command}\n     exit {result.returncode}; missing "
                      f"{missing}\n     output: {output[:1500]}")
        print(f"readme_calls: {len(found) - failures} of {len(found)} buf curl commands passed")
        return 1 if failures else 0
    finally:
        for process in processes:
            process.kill()
            process.wait()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
