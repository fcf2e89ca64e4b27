// Runs the Khronos glTF validator (npm package gltf-validator) on each file given and prints
// one line per file: "<file> errors=N warnings=N infos=N hints=N", then every message.
// Exits 1 if any file has an error or a warning, 2 on bad usage. Usage:
//   node tests/gltf_validate.js NODE_MODULES_DIR FILE...
'use strict';
const fs = require('fs');
const path = require('path');

const [modules, ...files] = process.argv.slice(2);
if (!modules || files.length === 0) {
  console.error('usage: node gltf_validate.js NODE_MODULES_DIR FILE...');
  process.exit(2);
}
const validator = require(path.resolve(modules, 'gltf-validator'));

async function check(file) {
  const data = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.join(path.dirname(file), decodeURIComponent(uri)), (err, bytes) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(bytes)));
      }),
  });
  const i = report.issues;
  console.log(`${file} errors=${i.numErrors} warnings=${i.numWarnings} infos=${i.numInfos} hints=${i.numHints}`);
  for (const m of i.messages) {
    console.log(`  ${m.severity} ${m.code} ${m.pointer || ''}: ${m.message}`);
  }
  return i.numErrors + i.numWarnings;
}

(async () => {
  let bad = 0;
  for (const f of files) {
    bad += await check(f);
  }
  process.exit(bad > 0 ? 1 : 0);
})().catch((e) => {
  console.error(`validator failed: ${e}`);
  process.exit(2);
});
