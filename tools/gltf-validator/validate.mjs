// Validate a glTF/GLB file with the Khronos validator; prints its JSON report on stdout.
// Usage: node validate.mjs FILE.glb | FILE.gltf (a .gltf's buffers and images are read beside it)
import { readFile } from "node:fs/promises";
import { dirname, join } from "node:path";
import validator from "gltf-validator";

const file = process.argv[2];
const data = new Uint8Array(await readFile(file));
const report = await validator.validateBytes(data, {
  maxIssues: 200,
  uri: file,
  externalResourceFunction: async (uri) =>
    new Uint8Array(await readFile(join(dirname(file), decodeURIComponent(uri)))),
});
process.stdout.write(JSON.stringify(report, null, 1));
