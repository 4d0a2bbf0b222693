# Writes the text file INPUT into the C++ source OUTPUT as the function NAME(), which
# returns it as one std::string. The text goes in as raw string literals of at most 30,000
# bytes, kept apart (a single long literal trips -Woverlength-strings) and joined once, at
# run time: as constexpr string_views, clang's constant evaluator runs out of steps measuring
# them.
# Usage: cmake -DINPUT=... -DOUTPUT=... -DNAME=... -DNAMESPACE=... -P embed_text.cmake
file(READ "${INPUT}" content)
set(delimiter "osteoscale_js")  # at most 16 characters
string(FIND "${content}" ")${delimiter}\"" clash)
if(NOT clash EQUAL -1)
  message(FATAL_ERROR "${INPUT} holds the raw-string delimiter ')${delimiter}\"'")
endif()
string(LENGTH "${content}" length)
set(chunks "")
set(offset 0)
while(offset LESS length)
  string(SUBSTRING "${content}" ${offset} 30000 chunk)
  string(APPEND chunks "    R\"${delimiter}(${chunk})${delimiter}\",\n")
  math(EXPR offset "${offset} + 30000")
endwhile()
file(WRITE "${OUTPUT}.tmp"
  "// Generated from ${INPUT} by cmake/embed_text.cmake; do not edit.\n"
  "#include <string>\n\n"
  "namespace ${NAMESPACE} {\n\n"
  "const std::string& ${NAME}() {\n"
  "  static const char* const kChunks[] = {\n${chunks}  };\n"
  "  static const std::string text = [] {\n"
  "    std::string joined;\n"
  "    for (const char* chunk : kChunks) joined += chunk;\n"
  "    return joined;\n"
  "  }();\n"
  "  return text;\n"
  "}\n\n"
  "}  // namespace ${NAMESPACE}\n")
file(RENAME "${OUTPUT}.tmp" "${OUTPUT}")
