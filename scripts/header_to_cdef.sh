#!/bin/sh
# Derives the cffi cdef text from the public header (DESIGN.md: cffi cannot
# parse preprocessor conditionals). Keeps integer #defines, drops every other
# directive, the extern "C" braces, the export macro and comments.
set -eu
sed -e 's:/\*.*\*/::g' "$1" | awk '
  BEGIN { incomment = 0 }
  {
    line = $0
    if (incomment) { if (index(line, "*/")) { line = substr(line, index(line, "*/") + 2); incomment = 0 } else next }
    if (index(line, "/*")) { line = substr(line, 1, index(line, "/*") - 1); incomment = 1 }
    sub(/\/\/.*$/, "", line)
    if (line ~ /^[ \t]*#[ \t]*define[ \t]+[A-Z0-9_]+[ \t]+-?[0-9]+[ \t]*$/) { print line; next }
    if (line ~ /^[ \t]*#/) next
    if (line ~ /extern "C"/) next
    gsub(/SUBSFM_API[ \t]*/, "", line)
    if (line ~ /^[ \t]*$/) next
    print line
  }' | awk '
  # drop the lone closing brace of extern "C" (a "}" line not ending a struct/enum)
  { lines[NR] = $0 }
  END {
    for (i = 1; i <= NR; i++) {
      if (lines[i] ~ /^}[ \t]*$/) continue
      print lines[i]
    }
  }'
