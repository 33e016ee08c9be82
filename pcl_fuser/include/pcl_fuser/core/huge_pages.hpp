#pragma once
// Transparent huge pages for a command-line tool's heap.
//
// Where the kernel gives huge pages only on request (THP "madvise", Debian's default), every
// fresh 4 KB page of a large buffer costs a page fault; on virtual machines that was 8-28% of a
// fuser_align run (weights, activations, point clouds). glibc asks for huge pages when started
// with GLIBC_TUNABLES=glibc.malloc.hugetlb=1, which can only be set before the process starts, so
// a tool calls this first thing in main(): it re-executes itself once with the tunable set. It
// does nothing if GLIBC_TUNABLES is already set (the user's choice wins), if
// PCL_FUSER_HUGE_PAGES=0, or if the re-exec fails (the run goes on unchanged). Libraries and the
// Python module cannot do this; set the variable in the environment instead.
#include <unistd.h>

#include <cstdlib>

namespace pcl_fuser {

inline void reexec_with_huge_pages(char** argv) {
  if (std::getenv("GLIBC_TUNABLES")) return;
  const char* opt = std::getenv("PCL_FUSER_HUGE_PAGES");
  if (opt && opt[0] == '0') return;
  if (setenv("GLIBC_TUNABLES", "glibc.malloc.hugetlb=1", 1) != 0) return;
  execv("/proc/self/exe", argv);
  unsetenv("GLIBC_TUNABLES");  // exec failed: carry on in this process
}

}  // namespace pcl_fuser
