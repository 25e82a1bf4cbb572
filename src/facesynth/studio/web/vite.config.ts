import { defineConfig } from "vite";

// Built into the Python package's static folder, which the studio server serves at "/".
export default defineConfig({
  base: "/",
  build: {
    outDir: "../static",
    emptyOutDir: true,
    chunkSizeWarningLimit: 2000,
    sourcemap: false,
  },
});
