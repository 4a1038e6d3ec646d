<?xml version="1.0"?>
<!-- The part of the CF standard name table (version 84) that woundflow files use; the
     checker reads it instead of downloading the whole table (the tests run offline). -->
<standard_name_table xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="cf-standard-name-table-1.1.xsd">
   <version_number>84</version_number>
   <last_modified>2024-01-19T15:55:10Z</last_modified>
   <institution>Centre for Environmental Data Analysis</institution>
   <contact>support@ceda.ac.uk</contact>
   <entry id="time">
      <canonical_units>s</canonical_units>
      <grib></grib>
      <amip></amip>
      <description>Variables with a standard_name of time should have units and a calendar.</description>
   </entry>
</standard_name_table>
