// The Khronos glTF validator (npm package gltf-validator) on each .glb named:
//   node tools/gltf_validate.js FILE.glb ...
// prints one JSON line per file: errors, warnings, infos, hints and the messages.
// NODE_PATH (or a node_modules beside a parent folder) must find gltf-validator;
// tools/setup.sh test installs it into .venv/node.
const validator = require("gltf-validator");
const fs = require("fs");

(async () => {
  for (const file of process.argv.slice(2)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)));
    const i = report.issues;
    console.log(JSON.stringify({
      file, errors: i.numErrors, warnings: i.numWarnings, infos: i.numInfos, hints: i.numHints,
      messages: i.messages.map((m) => `${m.code} ${m.pointer || ""}: ${m.message}`),
    }));
  }
})().catch((e) => { console.error(String(e)); process.exit(1); });
