"""Parses the files of deploy/ (the Kubernetes manifest with PyYAML, the
container file with dockerfile-parse), checks what sharded runs rely on, and
prints the facts the Rust test compares as JSON.

usage: check_deploy.py DEPLOY_DIR
"""
import json
import pathlib
import sys

import yaml
from dockerfile_parse import DockerfileParser

deploy = pathlib.Path(sys.argv[1])

docs = list(yaml.safe_load_all((deploy / "kubernetes/spindle-job.yaml").read_text()))
job = next(d for d in docs if d["kind"] == "Job")
claim = next(d for d in docs if d["kind"] == "PersistentVolumeClaim")
spec = job["spec"]
assert spec["completionMode"] == "Indexed", spec
pod = spec["template"]["spec"]
assert pod["restartPolicy"] == "Never", pod
(container,) = pod["containers"]
env = {e["name"]: e["value"] for e in container.get("env", [])}
(mount,) = container["volumeMounts"]
(volume,) = [v for v in pod["volumes"] if v["name"] == mount["name"]]
assert volume["persistentVolumeClaim"]["claimName"] == claim["metadata"]["name"], volume
assert "ReadWriteMany" in claim["spec"]["accessModes"], claim
rules = spec["podFailurePolicy"]["rules"]
assert any(r["action"] == "FailIndex" and r["onExitCodes"]["containerName"] == container["name"] for r in rules), rules

docker = DockerfileParser(path=str(deploy / "Dockerfile"))
stages = [i for i in docker.structure if i["instruction"] == "FROM"]
assert len(stages) >= 2, "multi-stage build"
final = docker.structure[docker.structure.index(stages[-1]):]
copies = [i["value"] for i in final if i["instruction"] in ("COPY", "ADD")]
assert all(c.startswith("--from=") for c in copies), f"the final stage takes only build outputs: {copies}"
entrypoint = json.loads(next(i["value"] for i in final if i["instruction"] == "ENTRYPOINT"))
binary = next(c.split()[-1] for c in copies if c.split()[1].endswith("/release/spindle"))
assert entrypoint == ["spindle"] and binary.endswith("/spindle"), (entrypoint, binary)
assert all("robots" in c for c in copies if "/release/" not in c), copies

print(json.dumps({
    "completions": spec["completions"],
    "shard_count": env.get("SPINDLE_SHARD_COUNT"),
    "args": container["args"],
    "mount": mount["mountPath"],
    "binary": binary,
}))
