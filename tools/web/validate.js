#!/usr/bin/env node
// Runs the Khronos glTF validator (npm package gltf-validator, pinned in
// package-lock.json) on each file named and prints one JSON report per file:
// the issue counts and every message (code, severity, pointer). Exit status 1
// when any file has an error. docs/gltf.md lists what it reports on ethead files.
//   usage: node tools/web/validate.js file.glb [file.gltf ...]
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

const severities = ['error', 'warning', 'info', 'hint'];

async function main(files) {
  if (files.length === 0) {
    console.error('usage: validate.js file.glb [file.gltf ...]');
    return 2;
  }
  let failed = false;
  for (const file of files) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
      uri: path.basename(file),
      maxIssues: 0,  // all of them
      externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri}`)),
    });
    const issues = report.issues;
    const summary = {
      file,
      validatorVersion: report.validatorVersion,
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      hints: issues.numHints,
      messages: issues.messages.map((m) => ({
        code: m.code, severity: severities[m.severity], pointer: m.pointer, message: m.message,
      })),
      info: report.info,
    };
    console.log(JSON.stringify(summary));
    if (issues.numErrors > 0) failed = true;
  }
  return failed ? 1 : 0;
}

// exitCode, not exit(): a piped stdout is flushed before node ends.
main(process.argv.slice(2)).then((code) => { process.exitCode = code; }, (e) => {
  console.error(`validate.js: ${e.stack || e}`);
  process.exitCode = 2;
});
