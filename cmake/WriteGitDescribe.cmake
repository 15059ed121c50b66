# Script mode (cmake -DSOURCE_DIR=... -DOUT=... -P WriteGitDescribe.cmake), run on every build by
# the handfit_version target: writes OUT with the tree's `git describe --always --dirty --tags`,
# and only when that text changed, so a commit or an edit re-stamps the version (reports,
# datasets, --version) without rebuilding anything else. Configure-time stamping went stale in a
# build directory that outlived a commit.
execute_process(COMMAND git describe --always --dirty --tags
                WORKING_DIRECTORY ${SOURCE_DIR}
                OUTPUT_VARIABLE describe
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT describe)
  set(describe "unknown")
endif()
set(text "#pragma once\n// Generated at build time by cmake/WriteGitDescribe.cmake; do not edit.\n#define HANDFIT_GIT_DESCRIBE \"${describe}\"\n")
set(old "")
if(EXISTS ${OUT})
  file(READ ${OUT} old)
endif()
if(NOT old STREQUAL text)
  file(WRITE ${OUT} "${text}")
endif()
