/* Internal to src/observe: the live view's page, embedded into the binary at
 * build time (cmake/embed.cmake generates the table from web/live.html,
 * web/live.js, web/live.css and uPlot's files under web/node_modules), so
 * that the page works with no network and no files beside the program. */
#ifndef DECO_WEB_ASSETS_H
#define DECO_WEB_ASSETS_H

#include <stddef.h>

typedef struct deco_web_asset {
  const char *name;          /* "live.html", "uPlot.iife.min.js", ... */
  const unsigned char *data; /* size bytes, then a NUL (not counted) */
  size_t size;
} deco_web_asset;

/* The assets, in the order the build lists them; static storage. */
extern const deco_web_asset deco_web_assets[];
extern const size_t deco_web_nassets;

#endif
